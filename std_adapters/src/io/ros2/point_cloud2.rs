//! `sensor_msgs/msg/PointCloud2`.

use super::{read_header, write_header, POINTCLOUD2_TYPE};
use crate::io::cdr::{CdrReader, CdrWriter};
use crate::io::cloud::Cloud;
use crate::io::IoError;

/// `sensor_msgs/msg/PointField`: one named field of every point.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointField {
    /// Field name, e.g. `x`, `intensity`.
    pub name: String,
    /// Byte offset of the field in a point.
    pub offset: u32,
    /// One of the datatype constants ([`PointField::FLOAT32`], ...).
    pub datatype: u8,
    /// Number of elements of the field.
    pub count: u32,
}

impl PointField {
    /// `int8`.
    pub const INT8: u8 = 1;
    /// `uint8`.
    pub const UINT8: u8 = 2;
    /// `int16`.
    pub const INT16: u8 = 3;
    /// `uint16`.
    pub const UINT16: u8 = 4;
    /// `int32`.
    pub const INT32: u8 = 5;
    /// `uint32`.
    pub const UINT32: u8 = 6;
    /// `float32`.
    pub const FLOAT32: u8 = 7;
    /// `float64`.
    pub const FLOAT64: u8 = 8;

    /// Bytes of one element of `datatype`; `None` for a value that is no datatype constant.
    pub fn datatype_size(datatype: u8) -> Option<u32> {
        match datatype {
            Self::INT8 | Self::UINT8 => Some(1),
            Self::INT16 | Self::UINT16 => Some(2),
            Self::INT32 | Self::UINT32 | Self::FLOAT32 => Some(4),
            Self::FLOAT64 => Some(8),
            _ => None,
        }
    }
}

/// A `sensor_msgs/msg/PointCloud2`, its header flattened to `stamp_ns` and `frame_id`.
///
/// The point at row `r`, column `c` starts at byte `r * row_step + c * point_step` of `data`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PointCloud2Msg {
    /// `header.stamp` in nanoseconds.
    pub stamp_ns: u64,
    /// `header.frame_id`.
    pub frame_id: String,
    /// Rows (1 for an unorganized cloud).
    pub height: u32,
    /// Points a row.
    pub width: u32,
    /// The layout of a point.
    pub fields: Vec<PointField>,
    /// Byte order of `data`.
    pub is_bigendian: bool,
    /// Bytes a point.
    pub point_step: u32,
    /// Bytes a row.
    pub row_step: u32,
    /// The points.
    pub data: Vec<u8>,
    /// Whether no point is invalid (NaN).
    pub is_dense: bool,
}

impl PointCloud2Msg {
    /// An unorganized cloud (`height` 1) of `points` as `x y z intensity`, `FLOAT32` at offsets
    /// 0, 4, 8, 12, `point_step` 16, little-endian. `is_dense` is true when every coordinate
    /// is finite. Fails past `u32` sizes.
    pub fn from_xyzi(stamp_ns: u64, frame_id: &str, points: &[[f32; 4]]) -> Result<Self, IoError> {
        let too_big = || IoError::InvalidData(format!("{} points", points.len()));
        let width = u32::try_from(points.len()).map_err(|_| too_big())?;
        let row_step = width.checked_mul(16).ok_or_else(too_big)?;
        let mut data = Vec::with_capacity(row_step as usize);
        for p in points {
            for v in p {
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
        let field = |name: &str, offset| PointField {
            name: name.to_string(),
            offset,
            datatype: PointField::FLOAT32,
            count: 1,
        };
        Ok(PointCloud2Msg {
            stamp_ns,
            frame_id: frame_id.to_string(),
            height: 1,
            width,
            fields: vec![
                field("x", 0),
                field("y", 4),
                field("z", 8),
                field("intensity", 12),
            ],
            is_bigendian: false,
            point_step: 16,
            row_step,
            data,
            is_dense: points.iter().all(|p| p[..3].iter().all(|v| v.is_finite())),
        })
    }

    /// Number of points, `width * height`.
    pub fn len(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The CDR message (little-endian, with its encapsulation header).
    pub fn encode(&self) -> Result<Vec<u8>, IoError> {
        let mut w = CdrWriter::with_capacity(self.data.len() + 128);
        write_header(&mut w, self.stamp_ns, &self.frame_id)?;
        w.u32(self.height);
        w.u32(self.width);
        w.seq_len(self.fields.len())?;
        for f in &self.fields {
            w.string(&f.name)?;
            w.u32(f.offset);
            w.u8(f.datatype);
            w.u32(f.count);
        }
        w.bool(self.is_bigendian);
        w.u32(self.point_step);
        w.u32(self.row_step);
        w.bytes(&self.data)?;
        w.bool(self.is_dense);
        Ok(w.into_bytes())
    }

    /// Decodes a CDR message. The layout is not checked here (see [`Self::to_xyz`]).
    pub fn decode(bytes: &[u8]) -> Result<Self, IoError> {
        let mut r = CdrReader::new(bytes, POINTCLOUD2_TYPE)?;
        let (stamp_ns, frame_id) = read_header(&mut r)?;
        let height = r.u32()?;
        let width = r.u32()?;
        // A field is at least 4 (name length) + 4 + 1 + 4 bytes.
        let n_fields = r.seq_len(13)?;
        let mut fields = Vec::with_capacity(n_fields);
        for _ in 0..n_fields {
            fields.push(PointField {
                name: r.string()?,
                offset: r.u32()?,
                datatype: r.u8()?,
                count: r.u32()?,
            });
        }
        let is_bigendian = r.bool()?;
        let point_step = r.u32()?;
        let row_step = r.u32()?;
        let data = r.bytes()?.to_vec();
        let is_dense = r.bool()?;
        r.finish()?;
        Ok(PointCloud2Msg {
            stamp_ns,
            frame_id,
            height,
            width,
            fields,
            is_bigendian,
            point_step,
            row_step,
            data,
            is_dense,
        })
    }

    /// `x y z` of every point in row-major order, NaN points included as they are.
    ///
    /// Works for any layout whose `x`, `y`, `z` fields are `FLOAT32` or `FLOAT64`, in either
    /// byte order, at any offsets and `point_step` / `row_step`. Errors
    /// ([`IoError::InvalidData`]) for a missing field, another datatype, a field beyond
    /// `point_step`, a row beyond `row_step`, or `data` not exactly `height * row_step` bytes.
    pub fn to_xyz(&self) -> Result<Vec<[f64; 3]>, IoError> {
        let l = self.layout();
        let fx = l.coordinate("x")?;
        let fy = l.coordinate("y")?;
        let fz = l.coordinate("z")?;
        l.map_points(|p| [fx.read(p), fy.read(p), fz.read(p)])
    }

    /// `x y z intensity` of every point as `f32` (the crate's point type), like
    /// [`Self::to_xyz`] but also requiring an `intensity` field, of any numeric datatype.
    /// `FLOAT64` values (and integers past 2^24) are rounded to `f32`.
    pub fn to_xyzi(&self) -> Result<Vec<[f32; 4]>, IoError> {
        let l = self.layout();
        let fi = l
            .intensity()?
            .ok_or_else(|| l.error("no field `intensity`"))?;
        l.xyzi(Some(&fi))
    }

    /// The points as a [`Cloud`], any layout: `x y z` as in [`Self::to_xyz`], `intensity`
    /// optional and of any numeric datatype (0 and `has_intensity == false` without one),
    /// other fields ignored. Organized clouds keep their `width` × `height`; invalid (NaN)
    /// points are kept. Errors as [`Self::to_xyz`], and for an `intensity` field that does not
    /// fit in `point_step` or has no valid datatype.
    pub fn to_cloud(&self) -> Result<Cloud, IoError> {
        points_to_cloud(&self.layout())
    }

    fn layout(&self) -> PointLayout<'_> {
        PointLayout {
            frame_id: &self.frame_id,
            fields: &self.fields,
            height: self.height,
            width: self.width,
            point_step: self.point_step,
            row_step: self.row_step,
            is_bigendian: self.is_bigendian,
            data: &self.data,
        }
    }
}

/// A borrowed view of the point layout of a [`PointCloud2Msg`], which the readers share.
///
/// The point at row `r`, column `c` starts at byte `r * row_step + c * point_step` of `data`.
struct PointLayout<'a> {
    /// The frame, for errors.
    frame_id: &'a str,
    fields: &'a [PointField],
    height: u32,
    width: u32,
    point_step: u32,
    row_step: u32,
    is_bigendian: bool,
    data: &'a [u8],
}

/// The points of `layout` as a [`Cloud`] (see [`PointCloud2Msg::to_cloud`]).
fn points_to_cloud(layout: &PointLayout<'_>) -> Result<Cloud, IoError> {
    let fi = layout.intensity()?;
    Ok(Cloud {
        points: layout.xyzi(fi.as_ref())?,
        has_intensity: fi.is_some(),
        width: layout.width,
        height: layout.height,
    })
}

impl PointLayout<'_> {
    fn error(&self, msg: impl std::fmt::Display) -> IoError {
        IoError::InvalidData(format!("PointCloud2 ({}): {msg}", self.frame_id))
    }

    fn find(&self, name: &str) -> Option<&PointField> {
        self.fields.iter().find(|f| f.name == name)
    }

    /// How to read coordinate `name`: it must exist and be `FLOAT32` or `FLOAT64` (integer
    /// coordinates would need a scale that the message does not carry).
    fn coordinate(&self, name: &str) -> Result<FieldReader, IoError> {
        let f = self
            .find(name)
            .ok_or_else(|| self.error(format!("no field `{name}`")))?;
        if !matches!(f.datatype, PointField::FLOAT32 | PointField::FLOAT64) {
            return Err(self.error(format!(
                "field `{name}` has datatype {}, not FLOAT32 (7) or FLOAT64 (8)",
                f.datatype
            )));
        }
        self.reader(f)
    }

    /// How to read `intensity`, if the layout has it (any numeric datatype). A field that is
    /// there but unreadable is an error rather than a cloud silently without intensity.
    fn intensity(&self) -> Result<Option<FieldReader>, IoError> {
        self.find("intensity").map(|f| self.reader(f)).transpose()
    }

    /// How to read the first element of `f`, checked to fit in `point_step`.
    fn reader(&self, f: &PointField) -> Result<FieldReader, IoError> {
        let name = &f.name;
        let size = PointField::datatype_size(f.datatype).ok_or_else(|| {
            self.error(format!(
                "field `{name}` has datatype {}, not a PointField datatype (1 to 8)",
                f.datatype
            ))
        })?;
        if f.count == 0 {
            return Err(self.error(format!("field `{name}` has count 0")));
        }
        if u64::from(f.offset) + u64::from(size) > u64::from(self.point_step) {
            return Err(self.error(format!(
                "field `{name}` at offset {} does not fit in point_step {}",
                f.offset, self.point_step
            )));
        }
        Ok(FieldReader {
            offset: f.offset as usize,
            datatype: f.datatype,
            big_endian: self.is_bigendian,
        })
    }

    /// `x y z intensity` (intensity 0 without `fi`) of every point.
    fn xyzi(&self, fi: Option<&FieldReader>) -> Result<Vec<[f32; 4]>, IoError> {
        let fx = self.coordinate("x")?;
        let fy = self.coordinate("y")?;
        let fz = self.coordinate("z")?;
        self.map_points(|p| {
            let i = fi.map_or(0.0, |fi| fi.read(p));
            [fx.read(p), fy.read(p), fz.read(p), i].map(|v| v as f32)
        })
    }

    /// `f` of the bytes of every point (row-major), after checking that the rows fit in `data`.
    fn map_points<T>(&self, f: impl Fn(&[u8]) -> T) -> Result<Vec<T>, IoError> {
        let (h, w) = (u64::from(self.height), u64::from(self.width));
        let (step, row) = (u64::from(self.point_step), u64::from(self.row_step));
        if w * step > row {
            return Err(self.error(format!(
                "width {w} × point_step {step} exceeds row_step {row}"
            )));
        }
        if h * row != self.data.len() as u64 {
            return Err(self.error(format!(
                "data has {} bytes, height {h} × row_step {row} = {}",
                self.data.len(),
                h * row
            )));
        }
        // An empty cloud: return before looping over up to 2^32 empty rows.
        if h == 0 || w == 0 {
            return Ok(Vec::new());
        }
        if step == 0 {
            return Err(self.error("point_step is 0"));
        }
        // Every point has `point_step` ≥ 1 bytes here (a field fits in it), so the points
        // number at most `data.len()`: the allocation is bounded by the message.
        let (step, row) = (self.point_step as usize, self.row_step as usize);
        let mut out = Vec::with_capacity(self.width as usize * self.height as usize);
        for r in self.data.chunks_exact(row) {
            for p in r[..self.width as usize * step].chunks_exact(step) {
                out.push(f(p));
            }
        }
        Ok(out)
    }
}

/// Reads one numeric field from the bytes of a point as `f64` (exact for every datatype but
/// 64-bit integers, which `PointField` does not have).
struct FieldReader {
    offset: usize,
    datatype: u8,
    big_endian: bool,
}

impl FieldReader {
    /// The value in `point`; NaN if `point` is too short (never the case after the layout
    /// checks, but this must not panic on any input).
    fn read(&self, point: &[u8]) -> f64 {
        let Some(b) = point.get(self.offset..) else {
            return f64::NAN;
        };
        macro_rules! num {
            ($t:ty) => {
                match b.first_chunk::<{ std::mem::size_of::<$t>() }>() {
                    Some(&a) if self.big_endian => f64::from(<$t>::from_be_bytes(a)),
                    Some(&a) => f64::from(<$t>::from_le_bytes(a)),
                    None => f64::NAN,
                }
            };
        }
        match self.datatype {
            PointField::INT8 => num!(i8),
            PointField::UINT8 => num!(u8),
            PointField::INT16 => num!(i16),
            PointField::UINT16 => num!(u16),
            PointField::INT32 => num!(i32),
            PointField::UINT32 => num!(u32),
            PointField::FLOAT32 => num!(f32),
            PointField::FLOAT64 => num!(f64),
            _ => f64::NAN,
        }
    }
}
