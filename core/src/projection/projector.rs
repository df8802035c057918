//! The projector: each scan is projected once into a slot of a fixed ring, and the pair
//! I_{k-1,k} (paper §3.4, `I_{k,k+1} = I_k || I_{k+1}`) is served from two slots in order.
//!
//! # Ring and scales
//!
//! Both frames of a pair use the same window and scale. In `Metric` that scale is always 1,
//! so a scan projected as the newer frame of one pair is, unchanged, the older frame of the
//! next: two slots, one projection per scan.
//!
//! In `RangeScaled` the pair's scale is the older frame's scale `s_{k-1}`, so scan k is
//! projected at `s_{k-1}` for the current pair. It can serve the next pair, whose scale is
//! its own `s_k`, only if `s_k == s_{k-1}`. The hysteresis of
//! [`Normalization::RangeScaled`] keeps the scale while the median range stays within its
//! band, and then the scan is projected once. When the scale steps, scan k is projected a
//! second time, at `s_k`, into the third slot, while the current pair is still served from
//! the other two; [`FrameReport::reprojected`] says so. If that second image would be empty
//! (every point outside the window at the new scale), scan k carries the pair's scale on.
//!
//! # Bad scans
//!
//! An empty scan, or one with no finite point inside the window, is an error. The ring then
//! keeps the last good scan as the older frame, so the next good scan pairs with it; only
//! the pair view of the previous call is withdrawn (its slot was reused).

use super::config::{Modality, Normalization, ProjectionConfig};
use super::kernel::{project_frame, FrameStats};
use super::rse;
use super::scale::{median_range, SCALE_SAMPLES};
use crate::error::Error;

/// What one successful [`Projector::push`] did.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameReport {
    /// Counts of the projection that is served in the pair.
    pub stats: FrameStats,
    /// The scale both frames of the served pair were normalized by (1 in `Metric`).
    pub pair_scale: f32,
    /// The robust scale measured on this scan (1 in `Metric`).
    pub measured_scale: f32,
    /// The scale this scan carries into the next pair as its older frame.
    pub carried_scale: f32,
    /// The scan was projected a second time, at its own scale (`RangeScaled` only).
    pub reprojected: bool,
    /// A pair is ready: this was not the first good scan since start or reset.
    pub pair_ready: bool,
}

/// The pair I_{k-1,k}: two stacked frame images (each `3H × W`) and their common scale.
#[derive(Copy, Clone, Debug)]
pub struct PairView<'a> {
    older: &'a [f32],
    newer: &'a [f32],
    scale: f32,
}

impl<'a> PairView<'a> {
    /// I_{k-1}, `3H × W` row-major.
    pub fn older(&self) -> &'a [f32] {
        self.older
    }

    /// I_k, `3H × W` row-major.
    pub fn newer(&self) -> &'a [f32] {
        self.newer
    }

    /// The scale both frames were divided by; multiply a predicted translation by it.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// Writes I_{k-1} || I_k (`6H × W`, eq. 6 and §3.4) into `out`.
    pub fn copy_to(&self, out: &mut [f32]) -> Result<(), Error> {
        if out.len() != self.older.len() + self.newer.len() {
            return Err(Error::BufferSize);
        }
        let (top, bottom) = out
            .split_at_mut_checked(self.older.len())
            .ok_or(Error::BufferSize)?;
        top.copy_from_slice(self.older);
        bottom.copy_from_slice(self.newer);
        Ok(())
    }
}

#[derive(Copy, Clone, Debug, PartialEq)]
struct Slot {
    index: usize,
    scale: f32,
}

/// Projects scans into a ring of frame images held in caller-provided storage of exactly
/// [`ProjectionConfig::storage_len`] floats (a `&mut [f32]`, an array or, with `std`, a
/// `Vec<f32>`). Nothing is allocated after construction.
pub struct Projector<B> {
    cfg: ProjectionConfig,
    storage: B,
    /// The served pair: (older slot, newer slot, scale).
    pair: Option<(usize, usize, f32)>,
    /// The last good scan, which will be the older frame of the next pair.
    next_older: Option<Slot>,
    samples: heapless::Vec<f64, SCALE_SAMPLES>,
    last_stats: FrameStats,
    constant_cost: bool,
    /// The scratch holds the organized scan of the last push, which succeeded (`rse`).
    organized_valid: bool,
}

impl<B: AsRef<[f32]> + AsMut<[f32]>> Projector<B> {
    /// Validates `cfg` and takes `storage`, which must hold exactly `cfg.storage_len()` floats.
    pub fn new(cfg: ProjectionConfig, storage: B) -> Result<Self, Error> {
        cfg.validate()?;
        if storage.as_ref().len() != cfg.storage_len() {
            return Err(Error::BufferSize);
        }
        Ok(Projector {
            cfg,
            storage,
            pair: None,
            next_older: None,
            samples: heapless::Vec::new(),
            last_stats: FrameStats::default(),
            constant_cost: false,
            organized_valid: false,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ProjectionConfig {
        &self.cfg
    }

    /// Constant cost (`RangeScaled` only): project every scan a second time at its own scale
    /// even when the hysteresis kept the pair's scale, into the spare slot, so that every
    /// frame does the same work. Off by default; the engine turns it on, because a frame
    /// whose scale steps would otherwise cost one projection more than the others (about 7 %
    /// of the flight model's frame in instructions). The results are the same either way.
    pub fn set_constant_cost(&mut self, on: bool) {
        self.constant_cost = on;
    }

    /// Forgets every frame; the next scan starts a new sequence.
    pub fn reset(&mut self) {
        self.pair = None;
        self.next_older = None;
        self.organized_valid = false;
    }

    /// Counts of the most recent call, failed calls included. A call that failed before
    /// projecting (empty scan, no usable scale) counts only what it looked at.
    pub fn last_stats(&self) -> FrameStats {
        self.last_stats
    }

    /// The `rse` modality's organized scan of the last successful push (the sensor grid's
    /// cells × [`crate::refine::grid::CELL_FLOATS`] floats, as [`crate::refine::grid::build`]
    /// lays them out); `None` for `depth`, and after a failed push.
    pub fn organized(&self) -> Option<&[f32]> {
        if !self.organized_valid {
            return None;
        }
        let start = self.cfg.ring_slots() * self.cfg.frame_len();
        self.storage.as_ref().get(start..)
    }

    /// The pair served by the last successful push, if it made one.
    pub fn pair(&self) -> Option<PairView<'_>> {
        let (older, newer, scale) = self.pair?;
        Some(PairView {
            older: self.slot(older)?,
            newer: self.slot(newer)?,
            scale,
        })
    }

    /// Projects one scan (points `[x, y, z]` in the sensor frame, metres) and makes the pair
    /// with the previous good scan. See the module docs for the ring and the error rules.
    /// After a failed push, [`Projector::pair`] is `None` until the next good one.
    pub fn push(&mut self, points: &[[f32; 3]]) -> Result<FrameReport, Error> {
        let result = self.push_scan(points);
        if result.is_err() {
            self.pair = None;
        }
        self.organized_valid = result.is_ok() && matches!(self.cfg.modality, Modality::Rse { .. });
        result
    }

    fn push_scan(&mut self, points: &[[f32; 3]]) -> Result<FrameReport, Error> {
        let cfg = self.cfg;
        let counted = FrameStats::counted(points.len(), cfg.max_points);
        self.last_stats = counted;
        if points.is_empty() {
            return Err(Error::EmptyScan);
        }
        let points = points.get(..cfg.max_points).unwrap_or(points);

        let previous = self.next_older;
        let (measured, own_scale) = self.scan_scale(points, counted, previous)?;
        let pair_scale = previous.map_or(own_scale, |p| p.scale);

        let [first_free, second_free] = free_slots(cfg.ring_slots(), previous.map(|p| p.index));
        let a = first_free.ok_or(Error::BufferSize)?;
        // Slot `a` may hold the newer frame of the served pair: withdraw that view first.
        self.pair = None;
        // The `rse` modality organizes the scan once; each image is then made from it.
        let organized = match cfg.modality {
            Modality::Depth => None,
            Modality::Rse { .. } => Some(rse::organize(&cfg, points, self.scratch_mut()?)?),
        };
        let mut stats = self.render(a, points, pair_scale, organized, None)?;
        stats.input = counted.input;
        stats.over_capacity = counted.over_capacity;
        self.last_stats = stats;
        if stats.used == 0 {
            return Err(Error::NoValidPoints);
        }

        let mut carried = Slot {
            index: a,
            scale: pair_scale,
        };
        let mut reprojected = false;
        if own_scale != pair_scale {
            if let Some(b) = second_free {
                let own = self.render(b, points, own_scale, organized, Some(a))?;
                if own.used > 0 {
                    carried = Slot {
                        index: b,
                        scale: own_scale,
                    };
                    reprojected = true;
                }
            }
        } else if self.constant_cost
            && matches!(cfg.normalization, Normalization::RangeScaled { .. })
        {
            if let Some(b) = second_free {
                // The same work as a scale step, into the spare slot; nothing reads it.
                self.render(b, points, own_scale, organized, Some(a))?;
            }
        }
        self.pair = previous.map(|p| (p.index, a, pair_scale));
        self.next_older = Some(carried);
        Ok(FrameReport {
            stats,
            pair_scale,
            measured_scale: measured,
            carried_scale: carried.scale,
            reprojected,
            pair_ready: previous.is_some(),
        })
    }

    /// The scan's measured range scale (`s` of [`Normalization::RangeScaled`]; 1 for metric
    /// images) and its own scale:
    /// the older frame's where the measured one is within the hysteresis of it, else the
    /// measured one. A scan with no finite point is `NoValidPoints`, every point counted
    /// non-finite.
    fn scan_scale(
        &mut self,
        points: &[[f32; 3]],
        counted: FrameStats,
        previous: Option<Slot>,
    ) -> Result<(f32, f32), Error> {
        let normalization = self.cfg.normalization;
        let measured = match normalization {
            Normalization::Metric => 1.0,
            Normalization::RangeScaled { .. } => {
                median_range(points, &mut self.samples).inspect_err(|e| {
                    if *e == Error::NoValidPoints {
                        // Every point considered was non-finite.
                        self.last_stats.non_finite = counted.input - counted.over_capacity;
                    }
                })?
            }
        };
        let own_scale = match (normalization, previous) {
            (Normalization::RangeScaled { hysteresis }, Some(p))
                if (measured - p.scale).abs() <= hysteresis * p.scale =>
            {
                p.scale
            }
            _ => measured,
        };
        Ok((measured, own_scale))
    }

    /// The frame image of `points` at `scale` into slot `index`: the depth projection, or
    /// the `rse` images of the scan `organized` into the scratch ([`rse::organize`]); for
    /// `rse`, `first` is the slot that already holds this scan's image at another scale, if
    /// any, whose scale-free images are reused ([`rse::rescaled`]).
    fn render(
        &mut self,
        index: usize,
        points: &[[f32; 3]],
        scale: f32,
        organized: Option<FrameStats>,
        first: Option<usize>,
    ) -> Result<FrameStats, Error> {
        let cfg = self.cfg;
        let Some(mut stats) = organized else {
            return project_frame(&cfg, points, scale, self.slot_mut(index)?);
        };
        let len = cfg.frame_len();
        let (ring, scratch) = self
            .storage
            .as_mut()
            .split_at_mut_checked(cfg.ring_slots() * len)
            .ok_or(Error::BufferSize)?;
        match first {
            Some(from) if from != index => {
                // Two distinct slots of the ring: split it between them.
                let (lo, hi) = (from.min(index), from.max(index));
                let (left, right) = ring
                    .split_at_mut_checked(hi * len)
                    .ok_or(Error::BufferSize)?;
                let low = left
                    .get_mut(lo * len..(lo + 1) * len)
                    .ok_or(Error::BufferSize)?;
                let high = right.get_mut(..len).ok_or(Error::BufferSize)?;
                let (src, dst) = if from < index {
                    (&*low, high)
                } else {
                    (&*high, low)
                };
                rse::rescaled(&cfg, scratch, scale, src, dst, &mut stats)?;
            }
            _ => {
                let image = ring
                    .get_mut(index * len..(index + 1) * len)
                    .ok_or(Error::BufferSize)?;
                rse::images(&cfg, scratch, scale, image, &mut stats)?;
            }
        }
        Ok(stats)
    }

    /// The scratch after the ring (the `rse` modality's organized scan).
    fn scratch_mut(&mut self) -> Result<&mut [f32], Error> {
        let start = self.cfg.ring_slots() * self.cfg.frame_len();
        self.storage
            .as_mut()
            .get_mut(start..)
            .ok_or(Error::BufferSize)
    }

    fn slot(&self, index: usize) -> Option<&[f32]> {
        let len = self.cfg.frame_len();
        self.storage.as_ref().get(index * len..(index + 1) * len)
    }

    fn slot_mut(&mut self, index: usize) -> Result<&mut [f32], Error> {
        let len = self.cfg.frame_len();
        self.storage
            .as_mut()
            .get_mut(index * len..(index + 1) * len)
            .ok_or(Error::BufferSize)
    }
}

#[cfg(feature = "std")]
impl Projector<std::vec::Vec<f32>> {
    /// A projector that owns its storage (allocated here, once).
    pub fn with_owned_storage(cfg: ProjectionConfig) -> Result<Self, Error> {
        cfg.validate()?;
        Projector::new(cfg, crate::owned::filled(cfg.storage_len(), 0.0)?)
    }
}

/// The first two ring slots other than `taken`.
fn free_slots(slots: usize, taken: Option<usize>) -> [Option<usize>; 2] {
    let mut free = (0..slots).filter(|&i| Some(i) != taken);
    [free.next(), free.next()]
}
