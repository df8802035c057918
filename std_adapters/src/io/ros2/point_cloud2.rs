//! `sensor_msgs/msg/PointCloud2`.

use super::{read_header, write_header, POINTCLOUD2_TYPE};
use crate::io::cdr::{CdrReader, CdrWriter};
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
        let fx = self.field_reader("x")?;
        let fy = self.field_reader("y")?;
        let fz = self.field_reader("z")?;
        self.map_points(|p| [fx.read(p), fy.read(p), fz.read(p)])
    }

    /// `x y z intensity` of every point as `f32` (the crate's point type), like
    /// [`Self::to_xyz`] but also requiring an `intensity` field. `FLOAT64` values are
    /// rounded to `f32`.
    pub fn to_xyzi(&self) -> Result<Vec<[f32; 4]>, IoError> {
        let fx = self.field_reader("x")?;
        let fy = self.field_reader("y")?;
        let fz = self.field_reader("z")?;
        let fi = self.field_reader("intensity")?;
        self.map_points(|p| [fx.read(p), fy.read(p), fz.read(p), fi.read(p)].map(|v| v as f32))
    }

    fn layout_error(&self, msg: impl std::fmt::Display) -> IoError {
        IoError::InvalidData(format!("PointCloud2 ({}): {msg}", self.frame_id))
    }

    /// How to read the first element of field `name` of a point.
    fn field_reader(&self, name: &str) -> Result<FieldReader, IoError> {
        let f = self
            .fields
            .iter()
            .find(|f| f.name == name)
            .ok_or_else(|| self.layout_error(format!("no field `{name}`")))?;
        let size = match f.datatype {
            PointField::FLOAT32 => 4,
            PointField::FLOAT64 => 8,
            d => {
                return Err(self.layout_error(format!(
                    "field `{name}` has datatype {d}, not FLOAT32 (7) or FLOAT64 (8)"
                )))
            }
        };
        if f.count == 0 {
            return Err(self.layout_error(format!("field `{name}` has count 0")));
        }
        if u64::from(f.offset) + size > u64::from(self.point_step) {
            return Err(self.layout_error(format!(
                "field `{name}` at offset {} does not fit in point_step {}",
                f.offset, self.point_step
            )));
        }
        Ok(FieldReader {
            offset: f.offset as usize,
            f64: size == 8,
            big_endian: self.is_bigendian,
        })
    }

    /// `f` of the bytes of every point, after checking that the rows fit in `data`.
    fn map_points<T>(&self, f: impl Fn(&[u8]) -> T) -> Result<Vec<T>, IoError> {
        let (h, w) = (u64::from(self.height), u64::from(self.width));
        let (step, row) = (u64::from(self.point_step), u64::from(self.row_step));
        if w * step > row {
            return Err(self.layout_error(format!(
                "width {w} × point_step {step} exceeds row_step {row}"
            )));
        }
        if h * row != self.data.len() as u64 {
            return Err(self.layout_error(format!(
                "data has {} bytes, height {h} × row_step {row} = {}",
                self.data.len(),
                h * row
            )));
        }
        let mut out = Vec::with_capacity(self.len());
        for r in 0..self.height as usize {
            let row = &self.data[r * self.row_step as usize..][..self.row_step as usize];
            for c in 0..self.width as usize {
                out.push(f(
                    &row[c * self.point_step as usize..][..self.point_step as usize]
                ));
            }
        }
        Ok(out)
    }
}

/// Reads one floating-point field from the bytes of a point (bounds checked beforehand).
struct FieldReader {
    offset: usize,
    f64: bool,
    big_endian: bool,
}

impl FieldReader {
    fn read(&self, point: &[u8]) -> f64 {
        let b = &point[self.offset..];
        if self.f64 {
            let a: [u8; 8] = [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
            if self.big_endian {
                f64::from_be_bytes(a)
            } else {
                f64::from_le_bytes(a)
            }
        } else {
            let a = [b[0], b[1], b[2], b[3]];
            f64::from(if self.big_endian {
                f32::from_be_bytes(a)
            } else {
                f32::from_le_bytes(a)
            })
        }
    }
}
