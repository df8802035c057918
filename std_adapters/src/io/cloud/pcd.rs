//! PCD files of the Point Cloud Library: `DATA ascii`, `binary` and `binary_compressed`,
//! versions 0.5 to 0.7, read and written with the `pcd-rs` crate.
//!
//! Reading takes any field layout: `x y z` as `F 4` or `F 8` (rounded to `f32`), an optional
//! intensity field named `intensity` (or else `i`) of any numeric type, every other field
//! (padding `_` included) skipped. Organized clouds keep `WIDTH × HEIGHT`, and NaN points are
//! kept. As in PCL, `VIEWPOINT` is parsed but not kept ([`Cloud`] has no sensor pose), and
//! bytes after the last point are ignored.
//!
//! Writing gives fields `x y z intensity`, `F 4` each, version 0.7, identity `VIEWPOINT`.
//! Binary encodings keep every bit; ascii keeps every bit of every non-NaN value (numbers are
//! printed in the shortest form that parses back to the same `f32`), and any NaN reads back
//! as the canonical quiet NaN (text has no way to spell a NaN's sign or payload).
//!
//! What is our own and why: `pcd-rs` trusts the header, so before it sees a file this module
//! checks every size the header declares against the bytes that are there. Unchecked, a
//! short `binary_compressed` block makes `pcd-rs` index out of bounds (a panic), its two
//! size words make it allocate up to 4 GiB each, a huge `COUNT` overflows its size
//! arithmetic, and a huge `POINTS` makes `Iterator::collect` reserve that many records.

use super::{check_shape, line_offset, write_atomic, Cloud, MEMORY_PATH};
use crate::io::IoError;
use pcd_rs::{DataKind, DynReader, DynRecord, Field, PcdMeta, Schema, ValueKind, WriterInit};
use std::io::Cursor;
use std::path::Path;

/// How [`write_pcd`] encodes the points (the `DATA` line).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PcdEncoding {
    /// One text line per point.
    Ascii,
    /// Little-endian records, 16 bytes a point.
    #[default]
    Binary,
    /// LZF-compressed columns (PCD 0.7).
    BinaryCompressed,
}

/// The largest ratio of decompressed to compressed bytes that LZF can reach: a 3-byte back
/// reference yields at most 264 bytes. A larger declared size cannot be genuine, and is
/// rejected before anything of that size is allocated.
const LZF_MAX_RATIO: u64 = 88;

/// Reads a PCD file (see the [module documentation](self)).
///
/// Errors: [`IoError::Io`]; [`IoError::Corrupt`] with the byte offset for a bad header, a
/// `WIDTH × HEIGHT` other than `POINTS`, data shorter than `POINTS` records, or a corrupt
/// compressed block; [`IoError::Malformed`] with the line number for a bad ascii point line;
/// [`IoError::Unsupported`] for a version, type or layout this reader does not take (no `x`,
/// `y` or `z`, or one that is not `F 4` / `F 8` with `COUNT 1`).
pub fn read_pcd(path: &Path) -> Result<Cloud, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    decode_at(&bytes, path)
}

/// [`read_pcd`] of the bytes of a PCD file in memory; errors name the path
/// [`MEMORY_PATH`].
pub fn decode_pcd(bytes: &[u8]) -> Result<Cloud, IoError> {
    decode_at(bytes, Path::new(MEMORY_PATH))
}

/// Writes `cloud` as a PCD file (fields `x y z intensity`, `F 4`) in `encoding`, keeping its
/// `width` and `height`. The bytes go to `<path>.partial`, then are renamed to `path`.
///
/// Errors: [`IoError::InvalidData`] for a cloud whose `width · height` is not its number of
/// points, or one too large for a `binary_compressed` block (4 GiB); [`IoError::Io`].
pub fn write_pcd(path: &Path, cloud: &Cloud, encoding: PcdEncoding) -> Result<(), IoError> {
    write_atomic(path, &encode_pcd(cloud, encoding)?)
}

/// The bytes of the PCD file that [`write_pcd`] writes.
pub fn encode_pcd(cloud: &Cloud, encoding: PcdEncoding) -> Result<Vec<u8>, IoError> {
    check_shape(cloud)?;
    let data_kind = match encoding {
        PcdEncoding::Ascii => DataKind::Ascii,
        PcdEncoding::Binary => DataKind::Binary,
        PcdEncoding::BinaryCompressed => DataKind::BinaryCompressed,
    };
    // pcd-rs writes the block sizes as `u32` without a check.
    if encoding == PcdEncoding::BinaryCompressed
        && cloud.points.len() as u64 * 16 > u64::from(u32::MAX)
    {
        return Err(IoError::InvalidData(format!(
            "{} points do not fit a PCD binary_compressed block (4 GiB)",
            cloud.points.len()
        )));
    }
    let schema: Schema = ["x", "y", "z", "intensity"]
        .into_iter()
        .map(|name| (name, ValueKind::F32, 1))
        .collect();
    let writer_error = |e: pcd_rs::Error| IoError::InvalidData(format!("PCD writer: {e}"));
    let mut out = Cursor::new(Vec::new());
    let mut writer = WriterInit {
        width: u64::from(cloud.width),
        height: u64::from(cloud.height),
        viewpoint: Default::default(),
        data_kind,
        schema: Some(schema),
        version: None,
    }
    .build_from_writer::<DynRecord, _>(&mut out)
    .map_err(writer_error)?;
    let pushed = cloud
        .points
        .iter()
        .try_for_each(|p| writer.push(&DynRecord(p.map(|v| Field::F32(vec![v])).to_vec())));
    // `finish` even after a failed push: pcd-rs's writer panics when dropped unfinished.
    let finished = writer.finish();
    pushed.and(finished).map_err(writer_error)?;
    Ok(out.into_inner())
}

/// Where the fields this reader uses are in a `DynRecord` (whose padding `_` fields are
/// dropped, so indices count non-padding fields only).
struct Layout {
    xyz: [usize; 3],
    intensity: Option<usize>,
}

/// Decodes `bytes`, naming `path` in errors.
fn decode_at(bytes: &[u8], path: &Path) -> Result<Cloud, IoError> {
    // The header, with pcd-rs; the cursor then stands at the first data byte.
    let mut cursor = Cursor::new(bytes);
    let meta = PcdMeta::from_reader(&mut cursor).map_err(|e| header_error(path, bytes, e))?;
    let data_start = cursor.position();
    let header = &bytes[..data_start as usize];
    let at_key = |key: &str| header_key_offset(header, key).unwrap_or(0);

    let layout = layout(path, &meta, at_key("FIELDS"))?;

    // Shape: WIDTH × HEIGHT must be POINTS (PCL requires it too).
    let (n, width, height) = (meta.num_points, meta.width, meta.height);
    if width.checked_mul(height) != Some(n) {
        return Err(IoError::corrupt(
            path,
            at_key("POINTS"),
            format!("WIDTH {width} × HEIGHT {height} is not POINTS {n}"),
        ));
    }

    // Sizes of one record, with overflow checks (pcd-rs computes them unchecked).
    let too_big = || {
        IoError::corrupt(
            path,
            at_key("COUNT"),
            "the declared record size overflows 64 bits",
        )
    };
    let mut record_bytes = 0u64;
    let mut record_values = 0u64;
    for f in meta.field_defs.iter() {
        let field_bytes = (f.kind.byte_size() as u64)
            .checked_mul(f.count)
            .ok_or_else(too_big)?;
        record_bytes = record_bytes.checked_add(field_bytes).ok_or_else(too_big)?;
        record_values = record_values.checked_add(f.count).ok_or_else(too_big)?;
    }

    // Every declared size against the bytes that are there, before pcd-rs allocates.
    let available = bytes.len() as u64 - data_start;
    let end = bytes.len() as u64;
    match meta.data {
        DataKind::Binary => {
            let need = n.checked_mul(record_bytes);
            if need.is_none_or(|need| need > available) {
                return Err(IoError::corrupt(
                    path,
                    end,
                    format!(
                        "POINTS {n} of {record_bytes} bytes each do not fit the {available} \
                         data bytes from byte {data_start} (truncated file?)"
                    ),
                ));
            }
        }
        DataKind::Ascii => {
            // A line of k values is at least 2k bytes ("0 0 0\n"), the last one 2k - 1.
            let need = n.checked_mul(record_values.saturating_mul(2));
            if need.is_none_or(|need| need > available.saturating_add(1)) {
                return Err(IoError::corrupt(
                    path,
                    end,
                    format!(
                        "POINTS {n} lines of {record_values} values cannot fit the {available} \
                         data bytes from byte {data_start} (truncated file?)"
                    ),
                ));
            }
        }
        DataKind::BinaryCompressed => {
            check_compressed_block(path, bytes, data_start, n, record_bytes)?;
        }
    }

    // After the data checks, so that a huge POINTS is reported as the data it lacks.
    let (Ok(width), Ok(height)) = (u32::try_from(width), u32::try_from(height)) else {
        return Err(IoError::unsupported(
            path,
            format!("WIDTH {width} × HEIGHT {height}: each must fit in 32 bits"),
        ));
    };

    // The points, with pcd-rs (the header is parsed again; it is short).
    let data_error = |e: pcd_rs::Error| match e {
        pcd_rs::Error::ParseError { desc, .. } => IoError::corrupt(
            path,
            data_start + 8,
            format!("binary_compressed data: {desc}"),
        ),
        e => IoError::corrupt(path, data_start, format!("PCD data: {e}")),
    };
    let reader = DynReader::from_bytes(bytes).map_err(data_error)?;
    let header_lines = header.iter().filter(|&&b| b == b'\n').count();
    // `n` is bounded by the file size now, so this allocation is too.
    let mut points = Vec::with_capacity(n as usize);
    for (i, record) in reader.enumerate() {
        let record = record.map_err(|e| match meta.data {
            DataKind::Ascii => {
                IoError::malformed(path, header_lines + i + 1, format!("PCD point {i}: {e}"))
            }
            DataKind::Binary => IoError::corrupt(
                path,
                data_start + i as u64 * record_bytes,
                format!("PCD point {i}: {e}"),
            ),
            DataKind::BinaryCompressed => IoError::corrupt(
                path,
                data_start + 8,
                format!("binary_compressed point {i}: {e}"),
            ),
        })?;
        let value = |k: usize| record.0.get(k).and_then(scalar_f32);
        let (Some(x), Some(y), Some(z)) = (
            value(layout.xyz[0]),
            value(layout.xyz[1]),
            value(layout.xyz[2]),
        ) else {
            // Unreachable for a record that matches the checked layout.
            return Err(IoError::corrupt(
                path,
                data_start,
                format!("PCD point {i}: no x y z"),
            ));
        };
        let intensity = layout.intensity.and_then(value).unwrap_or(0.0);
        points.push([x, y, z, intensity]);
    }
    if points.len() as u64 != n {
        return Err(IoError::corrupt(
            path,
            end,
            format!("POINTS {n} but the data holds {}", points.len()),
        ));
    }
    Ok(Cloud {
        points,
        has_intensity: layout.intensity.is_some(),
        width,
        height,
    })
}

/// The fields of `meta` this reader uses, or why it cannot read them.
fn layout(path: &Path, meta: &PcdMeta, fields_at: u64) -> Result<Layout, IoError> {
    // Index among the fields a DynRecord keeps (padding dropped), and the definition.
    let find = |name: &str| {
        meta.field_defs
            .iter()
            .filter(|f| !f.is_padding())
            .enumerate()
            .find(|(_, f)| f.name == name)
    };
    let mut xyz = [0; 3];
    for (slot, name) in xyz.iter_mut().zip(["x", "y", "z"]) {
        let Some((k, def)) = find(name) else {
            return Err(IoError::unsupported(
                path,
                format!("PCD has no `{name}` field (FIELDS at byte {fields_at})"),
            ));
        };
        if !matches!(def.kind, ValueKind::F32 | ValueKind::F64) || def.count != 1 {
            return Err(IoError::unsupported(
                path,
                format!(
                    "PCD field `{name}` is {:?} × {}; x y z must be F 4 or F 8 with COUNT 1",
                    def.kind, def.count
                ),
            ));
        }
        *slot = k;
    }
    let intensity = match find("intensity").or_else(|| find("i")) {
        Some((k, def)) => {
            if def.count != 1 {
                return Err(IoError::unsupported(
                    path,
                    format!(
                        "PCD intensity field `{}` has COUNT {}; it must be 1",
                        def.name, def.count
                    ),
                ));
            }
            Some(k)
        }
        None => None,
    };
    Ok(Layout { xyz, intensity })
}

/// Checks the `binary_compressed` block (`u32` compressed size, `u32` decompressed size,
/// LZF bytes) against `n` points of `record_bytes` and the bytes that are there.
fn check_compressed_block(
    path: &Path,
    bytes: &[u8],
    data_start: u64,
    n: u64,
    record_bytes: u64,
) -> Result<(), IoError> {
    let start = data_start as usize;
    let word = |at: usize| {
        bytes
            .get(at..at + 4)
            .map(|w| u64::from(u32::from_le_bytes([w[0], w[1], w[2], w[3]])))
    };
    let (Some(compressed), Some(decompressed)) = (word(start), word(start + 4)) else {
        return Err(IoError::corrupt(
            path,
            bytes.len() as u64,
            "binary_compressed data ends inside its 8-byte size header",
        ));
    };
    let expected = n.checked_mul(record_bytes);
    if expected != Some(decompressed) {
        return Err(IoError::corrupt(
            path,
            data_start + 4,
            format!(
                "binary_compressed block decompresses to {decompressed} bytes, but POINTS {n} \
                 of {record_bytes} bytes each need {}",
                expected.map_or("more than 2^64".to_string(), |e| e.to_string())
            ),
        ));
    }
    let available = bytes.len() as u64 - data_start - 8;
    if compressed > available {
        return Err(IoError::corrupt(
            path,
            bytes.len() as u64,
            format!(
                "binary_compressed block of {compressed} bytes, but only {available} follow \
                 (truncated file?)"
            ),
        ));
    }
    if decompressed > compressed * LZF_MAX_RATIO {
        return Err(IoError::corrupt(
            path,
            data_start,
            format!(
                "binary_compressed block of {compressed} bytes cannot decompress to \
                 {decompressed} bytes (LZF expands at most {LZF_MAX_RATIO}×)"
            ),
        ));
    }
    Ok(())
}

/// A one-value field as `f32` (`F 8` and integers rounded); `None` for a `COUNT` other
/// than 1.
fn scalar_f32(field: &Field) -> Option<f32> {
    fn one<T: Copy>(v: &[T]) -> Option<T> {
        match v {
            [x] => Some(*x),
            _ => None,
        }
    }
    Some(match field {
        Field::F32(v) => one(v)?,
        Field::F64(v) => one(v)? as f32,
        Field::I8(v) => f32::from(one(v)?),
        Field::I16(v) => f32::from(one(v)?),
        Field::I32(v) => one(v)? as f32,
        Field::I64(v) => one(v)? as f32,
        Field::U8(v) => f32::from(one(v)?),
        Field::U16(v) => f32::from(one(v)?),
        Field::U32(v) => one(v)? as f32,
        Field::U64(v) => one(v)? as f32,
    })
}

/// A header error of pcd-rs as an [`IoError`]. pcd-rs checks the entries only after reading
/// the whole header, so its line number is often the `DATA` line: the offset is that of the
/// entry its message names, where it names one, else of the line.
fn header_error(path: &Path, bytes: &[u8], e: pcd_rs::Error) -> IoError {
    const KEYS: [&str; 10] = [
        "VERSION",
        "FIELDS",
        "SIZE",
        "TYPE",
        "COUNT",
        "WIDTH",
        "HEIGHT",
        "VIEWPOINT",
        "POINTS",
        "DATA",
    ];
    match e {
        pcd_rs::Error::ParseError { line, desc } => {
            if desc.contains("nsupported") || desc.contains("not supported") {
                return IoError::unsupported(path, format!("PCD header: {desc}"));
            }
            let named = KEYS
                .iter()
                .find(|k| {
                    desc.split(|c: char| !c.is_ascii_uppercase())
                        .any(|w| w == **k)
                })
                .and_then(|k| header_key_offset(bytes, k));
            let offset = named.unwrap_or_else(|| line_offset(bytes, line));
            IoError::corrupt(path, offset, format!("PCD header: {desc}"))
        }
        e => IoError::corrupt(path, 0, format!("PCD header: {e}")),
    }
}

/// Byte offset of the header line whose keyword is `key`, looking no further than the
/// `DATA` line; `None` when there is none.
fn header_key_offset(bytes: &[u8], key: &str) -> Option<u64> {
    let mut start = 0;
    for line in bytes.split(|&b| b == b'\n') {
        let first = line
            .split(|b| b.is_ascii_whitespace())
            .find(|t| !t.is_empty());
        if first.is_some_and(|t| t.eq_ignore_ascii_case(key.as_bytes())) {
            return Some(start as u64);
        }
        if first.is_some_and(|t| t.eq_ignore_ascii_case(b"DATA")) {
            return None;
        }
        start += line.len() + 1;
    }
    None
}
