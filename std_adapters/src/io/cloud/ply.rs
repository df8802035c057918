//! PLY files (Polygon File Format): `ascii`, `binary_little_endian` and
//! `binary_big_endian`, read and written with the `ply-rs-bw` crate where it serves.
//!
//! Reading takes the `vertex` element: `x y z` as `float` or `double` (rounded to `f32`) and
//! an optional intensity property named `intensity` (or else `i`) of any scalar type. Other
//! properties and elements (faces, ...) are read past and dropped, so that a truncated or
//! inconsistent file is still an error. A PLY cloud is unorganized (`height` 1); bytes after
//! the last element are ignored.
//!
//! Writing gives one `vertex` element with `float x y z intensity`, PLY 1.0.
//!
//! Which parts are `ply-rs-bw` and which are ours, and why:
//! * the header, both ways, and the binary payloads, both ways: `ply-rs-bw`, after this
//!   module has checked every declared element count against the bytes that are there (an
//!   element with no properties and a huge count would otherwise loop for ever, and the
//!   vertex list would grow with the count, not the file);
//! * the ascii payload, both ways: ours, because `ply-rs-bw`'s ascii grammar takes only
//!   digit-form numbers (no `nan` or `inf`) while clouds keep their NaN points, and its writer
//!   prints NaN as `NaN`, which it cannot read back. Ours prints each `f32` in the shortest
//!   form that parses back to the same value (NaN as `nan`; a NaN's sign and payload have no
//!   text form and read back as the canonical quiet NaN);
//! * duplicate element or property names: rejected by us, since `ply-rs-bw` keeps only the
//!   last of each, which would silently shift every later byte of a binary payload.

use super::{check_shape, line_offset, write_atomic, Cloud, MEMORY_PATH};
use crate::io::IoError;
use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    Addable, ElementDef, Encoding, Header, Property, PropertyAccess, PropertyAccessResult,
    PropertyDef, PropertyType, ScalarType, Version,
};
use ply_rs_bw::writer::Writer;
use std::io::Cursor;
use std::path::Path;

/// How [`write_ply`] encodes the points (the `format` line).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum PlyEncoding {
    /// One text line per point.
    Ascii,
    /// Little-endian records, 16 bytes a point.
    #[default]
    BinaryLittleEndian,
    /// Big-endian records, 16 bytes a point.
    BinaryBigEndian,
}

/// The element holding the points.
const VERTEX: &str = "vertex";

/// Reads a PLY file (see the [module documentation](self)).
///
/// Errors: [`IoError::Io`]; [`IoError::Corrupt`] with the byte offset for a bad header,
/// duplicate names, counts the file cannot hold, or a binary payload that ends early;
/// [`IoError::Malformed`] with the line number for a bad ascii element line;
/// [`IoError::Unsupported`] for a file with no `vertex` element, or whose `x`, `y` or `z`
/// is missing or not a `float` / `double` scalar.
pub fn read_ply(path: &Path) -> Result<Cloud, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    decode_at(&bytes, path)
}

/// [`read_ply`] of the bytes of a PLY file in memory; errors name the path [`MEMORY_PATH`].
pub fn decode_ply(bytes: &[u8]) -> Result<Cloud, IoError> {
    decode_at(bytes, Path::new(MEMORY_PATH))
}

/// Writes `cloud` as a PLY file (`float x y z intensity`) in `encoding`. PLY has no rows:
/// the cloud reads back unorganized. The bytes go to `<path>.partial`, then are renamed to
/// `path`.
///
/// Errors: [`IoError::InvalidData`] for a cloud whose `width · height` is not its number of
/// points; [`IoError::Io`].
pub fn write_ply(path: &Path, cloud: &Cloud, encoding: PlyEncoding) -> Result<(), IoError> {
    write_atomic(path, &encode_ply(cloud, encoding)?)
}

/// The bytes of the PLY file that [`write_ply`] writes.
pub fn encode_ply(cloud: &Cloud, encoding: PlyEncoding) -> Result<Vec<u8>, IoError> {
    check_shape(cloud)?;
    let mut header = Header::new();
    header.encoding = match encoding {
        PlyEncoding::Ascii => Encoding::Ascii,
        PlyEncoding::BinaryLittleEndian => Encoding::BinaryLittleEndian,
        PlyEncoding::BinaryBigEndian => Encoding::BinaryBigEndian,
    };
    header.version = Version { major: 1, minor: 0 };
    header.comments.push("written by lidarpose".to_string());
    let mut vertex = ElementDef::new(VERTEX.to_string());
    vertex.count = cloud.points.len();
    for name in ["x", "y", "z", "intensity"] {
        vertex.properties.add(PropertyDef::new(
            name.to_string(),
            PropertyType::Scalar(ScalarType::Float),
        ));
    }
    header.elements.add(vertex.clone());

    let writer_error = |e: std::io::Error| IoError::InvalidData(format!("PLY writer: {e}"));
    let writer = Writer::<Vertex>::new();
    let mut out = Vec::with_capacity(128 + cloud.points.len() * 16);
    writer
        .write_header(&mut out, &header)
        .map_err(writer_error)?;
    for p in &cloud.points {
        let v = Vertex {
            x: p[0],
            y: p[1],
            z: p[2],
            intensity: Some(p[3]),
            i: None,
        };
        match encoding {
            PlyEncoding::Ascii => {
                let line = format!(
                    "{} {} {} {}\n",
                    fmt_f32(p[0]),
                    fmt_f32(p[1]),
                    fmt_f32(p[2]),
                    fmt_f32(p[3])
                );
                out.extend_from_slice(line.as_bytes());
            }
            PlyEncoding::BinaryLittleEndian => {
                writer
                    .write_little_endian_element(&mut out, &v, &vertex)
                    .map_err(writer_error)?;
            }
            PlyEncoding::BinaryBigEndian => {
                writer
                    .write_big_endian_element(&mut out, &v, &vertex)
                    .map_err(writer_error)?;
            }
        }
    }
    Ok(out)
}

/// `v` in the shortest form that parses back to the same `f32`: plain for magnitudes in
/// [1e-4, 1e15) and zero, scientific otherwise (so that subnormals do not print 45 digits);
/// `nan`, `inf`, `-inf`.
fn fmt_f32(v: f32) -> String {
    let a = v.abs();
    if v.is_nan() {
        "nan".to_string()
    } else if a == 0.0 || a.is_infinite() || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// A vertex as this module reads and writes it: the values of the properties it uses.
#[derive(Clone, Copy, Debug, Default)]
struct Vertex {
    x: f32,
    y: f32,
    z: f32,
    intensity: Option<f32>,
    i: Option<f32>,
}

impl Vertex {
    fn set(&mut self, name: &str, v: f32) -> PropertyAccessResult {
        match name {
            "x" => self.x = v,
            "y" => self.y = v,
            "z" => self.z = v,
            "intensity" => self.intensity = Some(v),
            "i" => self.i = Some(v),
            _ => return PropertyAccessResult::Ignored,
        }
        PropertyAccessResult::Set
    }
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Vertex::default()
    }

    // Scalars of any type (the header check has already required float / double x y z);
    // lists arrive here too, and are dropped.
    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        match property.to_f32_lossy() {
            Some(v) => self.set(name, v),
            None => PropertyAccessResult::Ignored,
        }
    }

    fn set_float(&mut self, name: &str, v: f32) -> PropertyAccessResult {
        self.set(name, v)
    }

    fn set_double(&mut self, name: &str, v: f64) -> PropertyAccessResult {
        self.set(name, v as f32)
    }

    fn get_float(&self, name: &str) -> Option<f32> {
        match name {
            "x" => Some(self.x),
            "y" => Some(self.y),
            "z" => Some(self.z),
            "intensity" => self.intensity,
            "i" => self.i,
            _ => None,
        }
    }
}

/// An element of no interest: every property is read past and dropped. Zero-sized, so a
/// `Vec` of them holds no memory.
#[derive(Clone, Copy, Debug)]
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

/// Decodes `bytes`, naming `path` in errors.
fn decode_at(bytes: &[u8], path: &Path) -> Result<Cloud, IoError> {
    let mut reader = Reader::new(Cursor::new(bytes));
    let header = Parser::<Vertex>::new()
        .read_header(&mut reader)
        .map_err(|e| {
            let offset = e.line().map_or(0, |line| line_offset(bytes, line));
            IoError::corrupt(path, offset, format!("PLY header: {}", one_line(&e)))
        })?;
    let data_start = reader.get_ref().position();
    let header_bytes = &bytes[..data_start as usize];
    check_unique_names(path, header_bytes, &header)?;

    let Some(vertex) = header.elements.get(VERTEX) else {
        return Err(IoError::unsupported(path, "PLY has no `vertex` element"));
    };
    for name in ["x", "y", "z"] {
        match vertex.properties.get(name).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(ScalarType::Float | ScalarType::Double)) => {}
            Some(t) => {
                return Err(IoError::unsupported(
                    path,
                    format!("PLY vertex property `{name}` is {t:?}; it must be float or double"),
                ))
            }
            None => {
                return Err(IoError::unsupported(
                    path,
                    format!("PLY vertex element has no `{name}` property"),
                ))
            }
        }
    }
    let intensity = ["intensity", "i"]
        .into_iter()
        .find(|name| vertex.properties.contains_key(*name));
    if let Some(name) = intensity {
        if let Some(PropertyType::List(..)) = vertex.properties.get(name).map(|p| &p.data_type) {
            return Err(IoError::unsupported(
                path,
                format!("PLY vertex property `{name}` is a list; intensity must be a scalar"),
            ));
        }
    }

    check_counts(path, bytes, data_start, &header)?;
    let vertices = match header.encoding {
        Encoding::Ascii => read_ascii(path, bytes, data_start, &header)?,
        Encoding::BinaryLittleEndian | Encoding::BinaryBigEndian => {
            read_binary(path, &mut reader, &header)?
        }
    };
    let points = vertices
        .into_iter()
        .map(|v| {
            let i = match intensity {
                Some("intensity") => v.intensity,
                Some(_) => v.i,
                None => None,
            };
            [v.x, v.y, v.z, i.unwrap_or(0.0)]
        })
        .collect();
    Ok(Cloud::unorganized(points, intensity.is_some()))
}

/// A `ply-rs-bw` error message on one line (it puts details on indented lines).
fn one_line(e: &impl std::fmt::Display) -> String {
    e.to_string()
        .split(['\n', '\r', '\t'])
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}

/// `ply-rs-bw` keeps only the last element or property of a name; a header that declares
/// one twice is rejected instead (its payload would be misread).
fn check_unique_names(path: &Path, header_bytes: &[u8], header: &Header) -> Result<(), IoError> {
    let keyword_lines = |keyword: &[u8]| {
        header_bytes
            .split(|&b| b == b'\n')
            .filter(|l| {
                l.split(|b| b.is_ascii_whitespace())
                    .find(|t| !t.is_empty())
                    .is_some_and(|t| t == keyword)
            })
            .count()
    };
    let properties: usize = header.elements.values().map(|e| e.properties.len()).sum();
    if keyword_lines(b"element") != header.elements.len()
        || keyword_lines(b"property") != properties
    {
        return Err(IoError::corrupt(
            path,
            0,
            "PLY header declares an element, or a property of one element, twice",
        ));
    }
    Ok(())
}

/// Bytes of one value of `t`.
fn scalar_bytes(t: &ScalarType) -> u64 {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// Checks that the declared element counts can fit the bytes after the header: at least one
/// byte (an ascii line) per element, and for binary payloads the fixed bytes of each
/// element (scalars and list lengths) for all of them. This bounds both the memory and the
/// time of the payload readers by the file size.
fn check_counts(
    path: &Path,
    bytes: &[u8],
    data_start: u64,
    header: &Header,
) -> Result<(), IoError> {
    let available = bytes.len() as u64 - data_start;
    let mut need = 0u64;
    for e in header.elements.values() {
        let count = e.count as u64;
        let min_bytes = match header.encoding {
            Encoding::Ascii => 1,
            // At least one byte each even with no properties: bounds the reading loop.
            _ => e
                .properties
                .values()
                .map(|p| match &p.data_type {
                    PropertyType::Scalar(t) | PropertyType::List(t, _) => scalar_bytes(t),
                })
                .sum::<u64>()
                .max(1),
        };
        need = need.saturating_add(count.saturating_mul(min_bytes));
    }
    if need > available {
        return Err(IoError::corrupt(
            path,
            bytes.len() as u64,
            format!(
                "the declared elements need at least {need} bytes, but {available} follow the \
                 header at byte {data_start} (truncated file?)"
            ),
        ));
    }
    Ok(())
}

/// The binary payload, with `ply-rs-bw`: the vertices kept, every other element read past.
fn read_binary(
    path: &Path,
    reader: &mut Reader<Cursor<&[u8]>>,
    header: &Header,
) -> Result<Vec<Vertex>, IoError> {
    let mut vertices = Vec::new();
    for e in header.elements.values() {
        let result = if e.name == VERTEX {
            Parser::<Vertex>::new()
                .read_payload_for_element(reader, e, header)
                .map(|v| vertices = v)
        } else {
            Parser::<Skip>::new()
                .read_payload_for_element(reader, e, header)
                .map(drop)
        };
        result.map_err(|err| {
            IoError::corrupt(
                path,
                reader.get_ref().position(),
                format!("PLY element `{}`: {}", e.name, one_line(&err)),
            )
        })?;
    }
    Ok(vertices)
}

/// The ascii payload (our own; see the module documentation): one line per element, each
/// value checked against its declared type.
fn read_ascii(
    path: &Path,
    bytes: &[u8],
    data_start: u64,
    header: &Header,
) -> Result<Vec<Vertex>, IoError> {
    let first_line = 1 + bytes[..data_start as usize]
        .iter()
        .filter(|&&b| b == b'\n')
        .count();
    let data = &bytes[data_start as usize..];
    // Lines with their newline, so that a final newline makes no extra empty line.
    let mut lines = data.split_inclusive(|&b| b == b'\n').enumerate();
    let mut vertices = Vec::new();
    for e in header.elements.values() {
        let keep = e.name == VERTEX;
        if keep {
            // A line of p values is at least 2p bytes (bounded by the file, not the count).
            vertices.reserve_exact(
                e.count
                    .min(data.len() / (2 * e.properties.len().max(1)) + 1),
            );
        }
        for k in 0..e.count {
            let Some((i, line)) = lines.next() else {
                return Err(IoError::corrupt(
                    path,
                    bytes.len() as u64,
                    format!(
                        "the file ends after {k} of the {} `{}` elements",
                        e.count, e.name
                    ),
                ));
            };
            let v = parse_ascii_element(line, e).map_err(|msg| {
                IoError::malformed(path, first_line + i, format!("`{}`: {msg}", e.name))
            })?;
            if keep {
                vertices.push(v);
            }
        }
    }
    Ok(vertices)
}

/// One ascii element line: every declared property, in order, and nothing after them.
fn parse_ascii_element(line: &[u8], e: &ElementDef) -> Result<Vertex, String> {
    let text = std::str::from_utf8(line).map_err(|_| "not valid UTF-8 text".to_string())?;
    // split_ascii_whitespace also drops the line's `\n` or `\r\n`.
    let mut tokens = text.split_ascii_whitespace();
    let mut v = Vertex::default();
    for (name, p) in &e.properties {
        let mut next = |what: &str| {
            tokens
                .next()
                .ok_or_else(|| format!("line ends before {what} of property `{name}`"))
        };
        match &p.data_type {
            PropertyType::Scalar(t) => {
                let token = next("the value")?;
                let value = parse_scalar(token, t)
                    .ok_or_else(|| format!("property `{name}`: `{token}` is not a {t:?}"))?;
                v.set(name, value);
            }
            PropertyType::List(index, t) => {
                let token = next("the length")?;
                let len = parse_list_len(token, index).ok_or_else(|| {
                    format!("property `{name}`: `{token}` is not a {index:?} list length")
                })?;
                for j in 0..len {
                    let token = next("a list value")?;
                    parse_scalar(token, t).ok_or_else(|| {
                        format!("property `{name}` value {j}: `{token}` is not a {t:?}")
                    })?;
                }
            }
        }
    }
    if let Some(extra) = tokens.next() {
        return Err(format!(
            "`{extra}`: more values than the {} declared properties",
            e.properties.len()
        ));
    }
    Ok(v)
}

/// `token` as a list length of index type `t`: a non-negative integer within `t`.
fn parse_list_len(token: &str, t: &ScalarType) -> Option<u64> {
    let max: u64 = match t {
        ScalarType::Char => i8::MAX as u64,
        ScalarType::UChar => u8::MAX.into(),
        ScalarType::Short => i16::MAX as u64,
        ScalarType::UShort => u16::MAX.into(),
        ScalarType::Int => i32::MAX as u64,
        ScalarType::UInt => u32::MAX.into(),
        ScalarType::Float | ScalarType::Double => return None,
    };
    token.parse::<u64>().ok().filter(|n| *n <= max)
}

/// `token` as a value of `t`, as `f32` (integers rounded); `None` when it is not one.
/// Floats take anything Rust's parser does, `nan` and `inf` included.
fn parse_scalar(token: &str, t: &ScalarType) -> Option<f32> {
    let int = |lo: i64, hi: i64| {
        token
            .parse::<i64>()
            .ok()
            .filter(|v| (lo..=hi).contains(v))
            .map(|v| v as f32)
    };
    match t {
        ScalarType::Char => int(i8::MIN.into(), i8::MAX.into()),
        ScalarType::UChar => int(0, u8::MAX.into()),
        ScalarType::Short => int(i16::MIN.into(), i16::MAX.into()),
        ScalarType::UShort => int(0, u16::MAX.into()),
        ScalarType::Int => int(i32::MIN.into(), i32::MAX.into()),
        ScalarType::UInt => int(0, u32::MAX.into()),
        ScalarType::Float => token.parse::<f32>().ok(),
        ScalarType::Double => token.parse::<f64>().ok().map(|v| v as f32),
    }
}
