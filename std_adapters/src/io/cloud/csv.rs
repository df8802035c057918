//! CSV / XYZ text clouds: one point a line, values separated by commas (spaces around them
//! allowed) or, on a line with no comma, by whitespace.
//!
//! * An optional header line (the first line that is not blank or a `#` comment, when none
//!   of its fields is a number) names the columns, e.g. `x,y,z,nx,ny,nz`: then `x`, `y`, `z`
//!   and `intensity` (or else `i`) are taken by name (ASCII case ignored, surrounding `"`
//!   dropped), and every line must have as many fields as the header.
//! * Without a header the first three columns are `x y z` and a fourth, if there is one, is
//!   the intensity; every line must have the field count of the first.
//! * Blank lines and lines starting with `#` are skipped. Values are parsed straight to
//!   `f32` (correctly rounded); `nan` and `inf` are taken (clouds keep NaN points).
//!
//! This reader is our own: there is no CSV dependency in the workspace, and the format is a
//! few lines of code.

use super::Cloud;
use crate::io::text::read_text;
use crate::io::IoError;
use std::path::Path;

/// Reads a CSV / XYZ cloud (see the [module documentation](self)), unorganized.
///
/// Errors: [`IoError::Io`]; [`IoError::Malformed`] with the line number for a line that is
/// not valid UTF-8, has an empty or non-numeric field, or has the wrong number of fields,
/// and for a header with no `x`, `y` or `z` column.
pub fn read_csv(path: &Path) -> Result<Cloud, IoError> {
    let text = read_text(path)?;
    parse_csv(&text, path)
}

/// Where the columns this reader uses are.
struct Columns {
    xyz: [usize; 3],
    intensity: Option<usize>,
    /// Fields every line must have.
    count: usize,
}

/// Parses the text of a CSV / XYZ cloud, naming `path` in errors.
fn parse_csv(text: &str, path: &Path) -> Result<Cloud, IoError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !(l.is_empty() || l.starts_with('#')));
    let mut points = Vec::new();
    let Some((first_no, first)) = lines.next() else {
        return Ok(Cloud::unorganized(points, false));
    };

    let fields = split_fields(first);
    let numeric = fields.iter().filter(|f| f.parse::<f32>().is_ok()).count();
    let (columns, first_data) = if numeric == 0 {
        (header_columns(path, first_no, &fields)?, None)
    } else if numeric == fields.len() {
        if fields.len() < 3 {
            return Err(IoError::malformed(
                path,
                first_no,
                format!("{} fields; a point needs at least x y z", fields.len()),
            ));
        }
        let columns = Columns {
            xyz: [0, 1, 2],
            intensity: (fields.len() >= 4).then_some(3),
            count: fields.len(),
        };
        (columns, Some((first_no, first)))
    } else {
        return Err(IoError::malformed(
            path,
            first_no,
            "neither a header (names only) nor a point (numbers only)",
        ));
    };

    for (no, line) in first_data.into_iter().chain(lines) {
        points.push(parse_point(path, no, line, &columns)?);
    }
    Ok(Cloud::unorganized(points, columns.intensity.is_some()))
}

/// The fields of `line`: comma-separated when it has a comma, else whitespace-separated;
/// each trimmed.
fn split_fields(line: &str) -> Vec<&str> {
    if line.contains(',') {
        line.split(',').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

/// The columns a header line names.
fn header_columns(path: &Path, line_no: usize, names: &[&str]) -> Result<Columns, IoError> {
    let find = |want: &str| {
        names
            .iter()
            .position(|n| n.trim_matches('"').trim().eq_ignore_ascii_case(want))
    };
    let mut xyz = [0; 3];
    for (slot, want) in xyz.iter_mut().zip(["x", "y", "z"]) {
        *slot = find(want).ok_or_else(|| {
            IoError::malformed(
                path,
                line_no,
                format!("header `{}` has no `{want}` column", names.join(",")),
            )
        })?;
    }
    Ok(Columns {
        xyz,
        intensity: find("intensity").or_else(|| find("i")),
        count: names.len(),
    })
}

/// One data line as a point.
fn parse_point(
    path: &Path,
    line_no: usize,
    line: &str,
    columns: &Columns,
) -> Result<[f32; 4], IoError> {
    let fields = split_fields(line);
    if fields.len() != columns.count {
        return Err(IoError::malformed(
            path,
            line_no,
            format!("{} fields, expected {}", fields.len(), columns.count),
        ));
    }
    // Every field must be a number, the unused ones too: a stray word is a broken line.
    let mut values = Vec::with_capacity(fields.len());
    for (k, field) in fields.iter().enumerate() {
        values.push(field.parse::<f32>().map_err(|_| {
            IoError::malformed(
                path,
                line_no,
                format!("field {}: `{field}` is not a number", k + 1),
            )
        })?);
    }
    let [x, y, z] = columns.xyz.map(|k| values[k]);
    let intensity = columns.intensity.map_or(0.0, |k| values[k]);
    Ok([x, y, z, intensity])
}
