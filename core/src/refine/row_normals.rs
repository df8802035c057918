//! The normals of one row of an organized scan, interior columns `1..cols − 1`, in passes
//! over the row that the compiler vectorizes (issue #18): the presence of each neighbour,
//! the two tangents component by component, the cross product and its tests, and last the
//! scaling to unit length one cell at a time (libm's square root is an instruction that
//! cannot be vectorized). The arithmetic is [`super::grid`]'s `normal`, operation for
//! operation, so the normals are the same bits; the two edge columns, whose neighbours wrap
//! or are missing, stay with it.

use libm::sqrtf;

/// Columns per chunk: the passes' scratch is a few fixed arrays of this length.
const CHUNK: usize = 64;

/// Three planes' rows (x, y, z), or the part of them a chunk reads.
pub(super) type Row<'a> = [&'a [f32]; 3];

/// `out[i] |= !v[i].is_nan()`: marks where a neighbour is there (an empty cell has a NaN x).
#[inline(always)]
fn mark_present(values: &[f32], out: &mut [bool; CHUNK]) {
    for (o, v) in out.iter_mut().zip(values) {
        *o |= !v.is_nan();
    }
}

/// One component of the tangent through a cell from its two neighbours `a`, `b` along one
/// direction: the central difference `b − a`, or one-sided from the centre `c` where a
/// neighbour is missing (its x, `ax` or `bx`, is NaN; `grid::tangent`).
#[inline(always)]
fn tangent_component(
    (ax, bx): (&[f32], &[f32]),
    (a, c, b): (&[f32], &[f32], &[f32]),
    out: &mut [f32; CHUNK],
) {
    let terms = out
        .iter_mut()
        .zip(ax.iter().zip(bx))
        .zip(a.iter().zip(c).zip(b));
    for ((o, (&ax, &bx)), ((&a, &c), &b)) in terms {
        let from = if ax.is_nan() { c } else { a };
        let to = if bx.is_nan() { c } else { b };
        *o = to - from;
    }
}

/// The tangent of every cell of a chunk along one direction, and whether it exists (one
/// neighbour at least). `a`, `b`: the neighbours' rows, `None` where the row is missing.
#[inline(always)]
fn tangent(
    centre: &Row<'_>,
    a: Option<&Row<'_>>,
    b: Option<&Row<'_>>,
    out: &mut [[f32; CHUNK]; 3],
    has: &mut [bool; CHUNK],
) {
    // A missing row stands in as the centre, tested on the centre's own component: the
    // selects then take the centre (`from = c`), as they do for a missing neighbour.
    let (sa, sb) = (a.unwrap_or(centre), b.unwrap_or(centre));
    for (k, o) in out.iter_mut().enumerate() {
        let (Some(&c), Some(&ak), Some(&bk)) = (centre.get(k), sa.get(k), sb.get(k)) else {
            continue;
        };
        let ax = if a.is_some() { sa[0] } else { c };
        let bx = if b.is_some() { sb[0] } else { c };
        tangent_component((ax, bx), (ak, c, bk), o);
    }
    has.fill(false);
    for r in [a, b].into_iter().flatten() {
        mark_present(r[0], has);
    }
}

/// `len` cells of a row from column `from`.
fn part<'a>(r: &Row<'a>, from: usize, len: usize) -> Option<Row<'a>> {
    let [x, y, z] = r;
    Some([
        x.get(from..from + len)?,
        y.get(from..from + len)?,
        z.get(from..from + len)?,
    ])
}

/// The normals of the interior columns of one row into `out` (the row's three normal
/// planes, `cols` long): `mid` is the row, `up`, `down` the rows above and below where
/// they exist. An empty cell, or one whose neighbours define no plane, gets NaN.
pub(super) fn interior<'a>(
    mid: &Row<'a>,
    up: Option<&Row<'a>>,
    down: Option<&Row<'a>>,
    out: &mut [&mut [f32]; 3],
) {
    let cols = mid[0].len();
    if cols < 3 || mid.iter().any(|p| p.len() != cols) {
        return;
    }
    let ok_len = |r: Option<&Row<'_>>| r.is_none_or(|r| r.iter().all(|p| p.len() == cols));
    if !(ok_len(up) && ok_len(down) && out.iter().all(|p| p.len() == cols)) {
        return;
    }
    let n = cols - 2;
    let mut start = 0;
    while start < n {
        let len = (n - start).min(CHUNK);
        // Column j of the chunk is column start + 1 + j of the row.
        let cut = |r: &Row<'a>, shift: usize| part(r, start + shift, len);
        let (Some(left), Some(centre), Some(right)) = (cut(mid, 0), cut(mid, 1), cut(mid, 2))
        else {
            return;
        };
        let above = up.and_then(|r| cut(r, 1));
        let below = down.and_then(|r| cut(r, 1));
        // A chunk without a filled cell (a spinning sensor's sky) has no normal.
        if centre[0].iter().all(|v| v.is_nan()) {
            for o in out.iter_mut() {
                if let Some(o) = o.get_mut(start + 1..start + 1 + len) {
                    o.fill(f32::NAN);
                }
            }
            start += len;
            continue;
        }
        let (mut tu, mut tv) = ([[0.0f32; CHUNK]; 3], [[0.0f32; CHUNK]; 3]);
        let (mut has_u, mut has_v) = ([false; CHUNK], [false; CHUNK]);
        tangent(&centre, Some(&left), Some(&right), &mut tu, &mut has_u);
        tangent(&centre, above.as_ref(), below.as_ref(), &mut tv, &mut has_v);
        let mut filled = [false; CHUNK];
        mark_present(centre[0], &mut filled);
        let (cr, len2, ok) = crossed(&tu, &tv, [&has_u, &has_v, &filled]);
        let [ox, oy, oz] = out;
        let (Some(ox), Some(oy), Some(oz)) = (
            ox.get_mut(start + 1..start + 1 + len),
            oy.get_mut(start + 1..start + 1 + len),
            oz.get_mut(start + 1..start + 1 + len),
        ) else {
            return;
        };
        to_unit_length(&cr, &len2, &ok, [ox, oy, oz]);
        start += len;
    }
}

/// The cross products `tu × tv` of a chunk, their squared lengths, and the plane test of
/// `grid::normal`: both tangents present (`flags[0]`, `flags[1]`), the cell filled
/// (`flags[2]`), and a cross product long enough against the tangents and finite.
#[inline(always)]
fn crossed(
    tu: &[[f32; CHUNK]; 3],
    tv: &[[f32; CHUNK]; 3],
    flags: [&[bool; CHUNK]; 3],
) -> ([[f32; CHUNK]; 3], [f32; CHUNK], [bool; CHUNK]) {
    let [has_u, has_v, filled] = flags;
    let (mut cr, mut len2, mut ok) = ([[0.0f32; CHUNK]; 3], [0.0f32; CHUNK], [false; CHUNK]);
    for j in 0..CHUNK {
        let at = |t: &[[f32; CHUNK]; 3]| t.each_ref().map(|p| p.get(j).copied().unwrap_or(0.0));
        let (a, b) = (at(tu), at(tv));
        let c = [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ];
        let l2 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2];
        let scale2 =
            (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) * (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
        let flag = |f: &[bool; CHUNK]| f.get(j).copied().unwrap_or(false);
        let good = flag(has_u) & flag(has_v) & flag(filled) & (l2 > 1e-6 * scale2) & l2.is_finite();
        for (p, v) in cr.iter_mut().zip(c) {
            if let Some(p) = p.get_mut(j) {
                *p = v;
            }
        }
        if let (Some(l), Some(o)) = (len2.get_mut(j), ok.get_mut(j)) {
            (*l, *o) = (l2, good);
        }
    }
    (cr, len2, ok)
}

/// The cross products `cr` (squared lengths `len2`) to unit length into the chunk's three
/// normal planes `out`, one by one; NaN where the plane test `ok` failed.
#[inline(always)]
fn to_unit_length(
    cr: &[[f32; CHUNK]; 3],
    len2: &[f32; CHUNK],
    ok: &[bool; CHUNK],
    out: [&mut [f32]; 3],
) {
    let [ox, oy, oz] = out;
    let [cx, cy, cz] = cr;
    let cells = ox
        .iter_mut()
        .zip(oy.iter_mut())
        .zip(oz.iter_mut())
        .zip(cx.iter().zip(cy).zip(cz))
        .zip(len2.iter().zip(ok));
    for ((((ox, oy), oz), ((&x, &y), &z)), (&l2, &good)) in cells {
        if good {
            let inv = 1.0 / sqrtf(l2);
            (*ox, *oy, *oz) = (x * inv, y * inv, z * inv);
        } else {
            (*ox, *oy, *oz) = (f32::NAN, f32::NAN, f32::NAN);
        }
    }
}

#[cfg(test)]
mod tests {
    //! The passes against `grid::normal` cell by cell, bit for bit, on rows with holes,
    //! with and without the rows above and below, over several chunks and a short tail.
    use super::*;
    use proptest::prelude::*;

    fn cell() -> impl Strategy<Value = [f32; 3]> {
        prop_oneof![
            6 => [-3.0f32..3.0, -3.0f32..3.0, 0.5f32..30.0],
            1 => Just([f32::NAN; 3]),
            // Collinear neighbours: no plane.
            1 => (0.0f32..2.0).prop_map(|t| [t, 0.0, 1.0]),
        ]
    }

    fn planes(cells: &[[f32; 3]]) -> [std::vec::Vec<f32>; 3] {
        [0, 1, 2].map(|k| cells.iter().map(|c| c[k]).collect())
    }

    proptest! {
        #[test]
        fn equal_normal_cell_by_cell(
            cols in 3usize..150,
            rows in proptest::collection::vec(proptest::collection::vec(cell(), 150), 3),
            up_present in any::<bool>(),
            down_present in any::<bool>(),
            sky in any::<bool>(),
        ) {
            let mut rows = rows;
            if sky {
                // Three quarters of the row empty: whole chunks without a filled cell.
                for c in rows[1].iter_mut().take(cols * 3 / 4 + 1).skip(1) {
                    *c = [f32::NAN; 3];
                }
            }
            let [up, mid, down] = [0, 1, 2].map(|r| planes(&rows[r][..cols]));
            let (up_row, mid_row, down_row) = (
                [&up[0][..], &up[1][..], &up[2][..]],
                [&mid[0][..], &mid[1][..], &mid[2][..]],
                [&down[0][..], &down[1][..], &down[2][..]],
            );
            let mut out = [vec![0.0f32; cols], vec![0.0; cols], vec![0.0; cols]];
            {
                let [a, b, c] = &mut out;
                let mut out = [&mut a[..], &mut b[..], &mut c[..]];
                interior(
                    &mid_row,
                    up_present.then_some(&up_row),
                    down_present.then_some(&down_row),
                    &mut out,
                );
            }
            let at = |p: &[&[f32]; 3], c: usize| [p[0][c], p[1][c], p[2][c]];
            #[allow(clippy::needless_range_loop)] // c indexes four rows and the output.
            for c in 1..cols - 1 {
                let centre = at(&mid_row, c);
                let want = if centre[0].is_nan() {
                    [f32::NAN; 3]
                } else {
                    super::super::grid::normal(
                        centre,
                        at(&mid_row, c - 1),
                        at(&mid_row, c + 1),
                        if up_present { at(&up_row, c) } else { [f32::NAN; 3] },
                        if down_present { at(&down_row, c) } else { [f32::NAN; 3] },
                    )
                };
                let got = [out[0][c], out[1][c], out[2][c]];
                prop_assert_eq!(got.map(f32::to_bits), want.map(f32::to_bits), "column {}", c);
            }
        }
    }
}
