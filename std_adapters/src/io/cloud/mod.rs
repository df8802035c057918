//! Point-cloud files: PCD, PLY, KITTI .bin and CSV/XYZ (readers and writers being written;
//! see issue #6). [`Cloud`] is the in-memory form every reader returns, MCAP's included.

/// A point cloud as read from a file or a message.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cloud {
    /// `x y z intensity` per point, sensor frame, metres. Intensity is 0 when the source has
    /// none. Invalid points (NaN) are kept, as the source had them: the engine drops and
    /// counts them.
    pub points: Vec<[f32; 4]>,
    /// Whether the source had an intensity field.
    pub has_intensity: bool,
    /// Organized clouds: points per row (`width · height == points.len()`); unorganized:
    /// `width == points.len()`, `height == 1`.
    pub width: u32,
    /// Rows (1 for an unorganized cloud).
    pub height: u32,
}

impl Cloud {
    /// An unorganized cloud.
    pub fn unorganized(points: Vec<[f32; 4]>, has_intensity: bool) -> Cloud {
        let width = u32::try_from(points.len()).unwrap_or(u32::MAX);
        Cloud {
            points,
            has_intensity,
            width,
            height: 1,
        }
    }

    /// The `x y z` of every point.
    pub fn xyz(&self) -> Vec<[f32; 3]> {
        self.points.iter().map(|p| [p[0], p[1], p[2]]).collect()
    }

    /// Points held.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether it holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}
