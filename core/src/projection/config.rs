//! Projection configuration: the window, the quantization q_f and the normalization.
//!
//! # Geometry (paper eq. 4–6)
//!
//! A point `p` (sensor frame, metres) is first normalized, `p' = p / s`, where `s = 1` in
//! [`Normalization::Metric`] and `s` is a robust range of the older frame of the pair in
//! [`Normalization::RangeScaled`]. It is then quantized with q_f (eq. 4) relative to the
//! window centre `c` (metres in `Metric`, units of `s` in `RangeScaled`):
//!
//! ```text
//! g_a = q_f · (p'_a − c_a)        for a ∈ {x, y, z}        (cells, real-valued)
//! ```
//!
//! Each plane (eq. 5) takes two axes as its row and column and the third as depth:
//!
//! | plane | rows (H)  | columns (W) | depth (D) |
//! |-------|-----------|-------------|-----------|
//! | XY    | x         | y           | z         |
//! | XZ    | x         | z           | y         |
//! | YZ    | y         | z           | x         |
//!
//! A point lands in a plane only if `|g_row| < H/2`, `|g_col| < W/2` and `|g_depth| < D/2`
//! (the window is open at both ends, so it is symmetric about the centre); otherwise it is
//! outside that plane's window. Its pixel is `row = ⌊g_row + H/2⌋`, `col = ⌊g_col + W/2⌋`
//! (nearest-neighbour binning: one point, one pixel, no splatting; clamped to `H − 1`,
//! `W − 1` where f32 rounding of the sum reaches the edge), and its depth coordinate is
//! `d = g_depth + D/2`.
//!
//! # Pixel values, z-buffer rule, empty pixels
//!
//! * Value of a point: `(D − d_q) / D`, where `d_q = ⌊d⌋` when [`ProjectionConfig::quantize_depth`]
//!   is set (eq. 4 quantizes the whole vertex) and `d_q = d` otherwise. Values lie in `(0, 1]`:
//!   `1` at the window's near face (smallest depth coordinate), falling towards the far face.
//! * Z-buffer: a pixel keeps the **largest** value, that is the point nearest to the near face
//!   (the surface a viewer looking along +depth sees first). Ties give the same value.
//! * Empty pixels hold exactly `0.0`, which no point can produce.
//!
//! # Axis permutations
//!
//! Swapping y and z exchanges the XY and XZ planes exactly (any H, W, D) and
//! transposes YZ when `H = W`. With square planes (`H = W = D`), swapping x and y exchanges
//! XZ and YZ and transposes XY, and swapping x and z turns XY, XZ and YZ into the transposes
//! of YZ, XZ and XY. The property tests hold the kernel to this table.
//!
//! # Stacking
//!
//! I_k stacks the planes vertically (eq. 6): XY in rows `0..H`, XZ in `H..2H`, YZ in `2H..3H`,
//! row-major, `W` columns. The pair `I_{k-1,k}` is I_{k-1} above I_k (`6H × W`).

use crate::error::Error;
use crate::refine::grid::{SensorGrid, CELL_FLOATS};

/// The largest plane side and depth extent accepted, in cells.
pub const MAX_PLANE_SIDE: usize = 4096;

/// The largest scan capacity accepted, in points (`max_points`; 2^20, four times an
/// Ouster OS2-128's scan): the engine sizes its buffers by it at init.
pub const MAX_POINTS: usize = 1 << 20;

/// How the points of a pair are normalized before quantization.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Normalization {
    /// The paper as written: metres, `s = 1`.
    Metric,
    /// Divide the pair's points by a robust scale `s` of the older frame (the median range of
    /// a fixed-size strided sample of its finite points), so that one model covers a
    /// 1200 m → 20 m descent. The network then predicts translation in units of `s`.
    ///
    /// `hysteresis` (a ratio, `0 ≤ h < 1`) keeps the previous frame's scale while the new
    /// frame's median range stays within `±h` of it. With `h = 0` every frame gets its own
    /// median; with `h > 0` the scale steps only when the range has moved by more than `h`,
    /// so most scans are projected once instead of twice (see [`crate::projection::Projector`]).
    RangeScaled {
        /// Relative band within which the previous scale is kept.
        hysteresis: f32,
    },
}

/// What a frame image holds: the model's `lidarpose.modality` (issue #21). The pair layout
/// (three planes of `H × W` per frame, I_{k-1} above I_k) is the same for both, so the
/// alignment of plane 0, the network and everything after it do not depend on it.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Modality {
    /// `depth`: the orthographic depth projections onto XY, XZ and YZ (eq. 4–6, §3.4).
    Depth,
    /// `rse`: the flash LiDAR's range, slope and elevation images (§3.1, Table 4), made
    /// from the points on the sensor's own pinhole grid and binned to `H × W`
    /// ([`crate::projection::rse`]). The window fields (`depth_cells`, `q_f`, `centre`,
    /// `quantize_depth`) do not enter these images.
    Rse {
        /// The flash LiDAR's pinhole grid; its rows and columns must be multiples of
        /// `plane_h` and `plane_w`.
        sensor: SensorGrid,
    },
}

impl Modality {
    /// The metadata name: `depth` or `rse`.
    pub const fn name(&self) -> &'static str {
        match self {
            Modality::Depth => "depth",
            Modality::Rse { .. } => "rse",
        }
    }
}

/// Everything that decides the projected images. It goes into the model metadata: a model is
/// only valid for the configuration it was trained with.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ProjectionConfig {
    /// Plane height H in cells (rows); paper: 128.
    pub plane_h: usize,
    /// Plane width W in cells (columns); paper: 32.
    pub plane_w: usize,
    /// Depth extent D in cells along each plane's depth axis.
    pub depth_cells: usize,
    /// Quantization factor q_f of eq. 4, cells per metre (`Metric`) or per unit of `s`.
    pub q_f: f32,
    /// Window centre `c` (metres in `Metric`, units of `s` in `RangeScaled`).
    pub centre: [f32; 3],
    /// How the points are normalized.
    pub normalization: Normalization,
    /// Quantize the depth coordinate too (eq. 4 as written) or keep it continuous.
    pub quantize_depth: bool,
    /// Capacity, 1 to [`MAX_POINTS`]: points past this index in a scan are counted as over
    /// capacity and ignored.
    pub max_points: usize,
    /// What the frame images hold (depth projections, or range, slope and elevation).
    pub modality: Modality,
}

impl Default for ProjectionConfig {
    /// The paper's defaults: 128 × 32 planes, q_f = 20, metric, quantized depth.
    fn default() -> Self {
        ProjectionConfig {
            plane_h: 128,
            plane_w: 32,
            depth_cells: 128,
            q_f: 20.0,
            centre: [0.0; 3],
            normalization: Normalization::Metric,
            quantize_depth: true,
            max_points: 131_072,
            modality: Modality::Depth,
        }
    }
}

impl ProjectionConfig {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), Error> {
        let side_ok = |n: usize| (1..=MAX_PLANE_SIDE).contains(&n);
        let sides = side_ok(self.plane_h) && side_ok(self.plane_w) && side_ok(self.depth_cells);
        let q_ok = self.q_f.is_finite() && self.q_f > 0.0;
        let centre_ok = self.centre.iter().all(|c| c.is_finite());
        let norm_ok = match self.normalization {
            Normalization::Metric => true,
            Normalization::RangeScaled { hysteresis } => (0.0..1.0).contains(&hysteresis),
        };
        let cap_ok = (1..=MAX_POINTS).contains(&self.max_points);
        let modality_ok = match self.modality {
            Modality::Depth => true,
            // A flash LiDAR's grid that bins exactly into the planes.
            Modality::Rse { sensor } => {
                let (rows, cols) = sensor.dims();
                matches!(sensor, SensorGrid::Pinhole { .. })
                    && sensor.is_valid()
                    && rows <= MAX_PLANE_SIDE
                    && cols <= MAX_PLANE_SIDE
                    && sides
                    && rows % self.plane_h == 0
                    && cols % self.plane_w == 0
            }
        };
        if sides && q_ok && centre_ok && norm_ok && cap_ok && modality_ok {
            Ok(())
        } else {
            Err(Error::InvalidConfig)
        }
    }

    /// Floats in one plane, `H · W`.
    pub const fn plane_len(&self) -> usize {
        self.plane_h * self.plane_w
    }

    /// Floats in one stacked frame image I_k, `3 · H · W` (eq. 6).
    pub const fn frame_len(&self) -> usize {
        3 * self.plane_len()
    }

    /// Floats in the pair I_{k-1,k}, `6 · H · W`: the network input.
    pub const fn pair_len(&self) -> usize {
        2 * self.frame_len()
    }

    /// Ring slots the projector needs: two in `Metric`, three in `RangeScaled` (the third
    /// holds the new frame re-projected at its own scale while the pair is still served).
    pub const fn ring_slots(&self) -> usize {
        match self.normalization {
            Normalization::Metric => 2,
            Normalization::RangeScaled { .. } => 3,
        }
    }

    /// Floats of the organized scan the `rse` modality builds each scan on (the sensor's
    /// cells × [`CELL_FLOATS`]; 0 for `depth`).
    pub fn scratch_len(&self) -> usize {
        match self.modality {
            Modality::Depth => 0,
            Modality::Rse { sensor } => sensor.cells() * CELL_FLOATS,
        }
    }

    /// Length of the storage a [`crate::projection::Projector`] needs, in `f32`s: the ring
    /// of frame images, then the scratch of [`ProjectionConfig::scratch_len`].
    pub fn storage_len(&self) -> usize {
        self.ring_slots() * self.frame_len() + self.scratch_len()
    }
}
