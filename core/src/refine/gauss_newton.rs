//! One Gauss–Newton pass of point-to-plane registration with projective association: each
//! sampled source point (scan k) is moved into frame k−1 by the current estimate, projected
//! onto the older scan's grid, and matched to the nearest return of that cell and its eight
//! neighbours; the residual is the distance to that return's tangent plane,
//! `r = n · (A p − m)`, Huber-weighted. With the left perturbation `A ← exp(δ) A`,
//! `δ = (ω, v)`, the Jacobian row is `[(A p × n)ᵀ, nᵀ]`.

use super::chunk_cells::{self, Cells, CHUNK, NO_CELL};
use super::grid::{pinhole_cell, Planes, SensorGrid};
use crate::triangle::triangle_products;
use nalgebra::{Matrix6, Vector3, Vector6};

/// The Gauss–Newton normal equations of one pass (`H δ = −g`): their sums, not surface normals.
#[derive(Copy, Clone, Debug)]
pub struct NormalEquations {
    /// `Σ w J Jᵀ`.
    pub h: Matrix6<f64>,
    /// `Σ w J r`.
    pub g: Vector6<f64>,
    /// `Σ w`.
    pub weight: f64,
    /// `Σ w r²`.
    pub weighted_sq: f64,
    /// `Σ ρ` over the matches (for the degeneracy normalization).
    pub range_sum: f64,
    /// Source points that were valid.
    pub sources: u32,
    /// Sources matched within the gate.
    pub matched: u32,
}

impl NormalEquations {
    /// No term yet.
    pub(super) fn empty() -> NormalEquations {
        NormalEquations {
            h: Matrix6::zeros(),
            g: Vector6::zeros(),
            weight: 0.0,
            weighted_sq: 0.0,
            range_sum: 0.0,
            sources: 0,
            matched: 0,
        }
    }
}

impl NormalEquations {
    /// One match's term: residual `res` of the point at lever arm `q` (its range `rho`)
    /// against the plane of normal `n`, Huber-weighted with k = `huber_k` metres, into `h`
    /// and the other sums.
    #[inline(always)]
    pub(super) fn add_match(
        &mut self,
        h: &mut LowerSums,
        q: &Vector3<f32>,
        n: &Vector3<f32>,
        res: f64,
        huber_k: f32,
        rho: f32,
    ) {
        self.matched += 1;
        let k = f64::from(huber_k);
        let w = if res.abs() <= k { 1.0 } else { k / res.abs() };
        let j = jacobian(q, n);
        h.add(w, &j);
        self.g += j * (w * res);
        self.weight += w;
        self.weighted_sq += w * res * res;
        self.range_sum += f64::from(rho);
    }
}

/// The diagonal `S` that takes the rotation block to metres at `mean_range` (the
/// normalization of [`normalized_hessian`]).
fn range_scaling(mean_range: f64) -> Vector6<f64> {
    let r = 1.0 / mean_range;
    Vector6::new(r, r, r, 1.0, 1.0, 1.0)
}

/// The Jacobian row of a point-to-plane residual at point `q` with normal `n` under the left
/// perturbation `(ω, v)`: `[(q × n)ᵀ, nᵀ]`.
fn jacobian(q: &Vector3<f32>, n: &Vector3<f32>) -> Vector6<f64> {
    let qxn = q.cross(n);
    Vector6::new(
        f64::from(qxn.x),
        f64::from(qxn.y),
        f64::from(qxn.z),
        f64::from(n.x),
        f64::from(n.y),
        f64::from(n.z),
    )
}

/// `Σ w j jᵀ` on the lower triangle and the diagonal, column by column (21 sums, not 36),
/// each term rounded as nalgebra's `ger` rounds it (`(w j_col) j_row`): the Cholesky solve
/// and the symmetric eigen decomposition read that triangle only, so they see the same bits
/// as with `ger`.
#[derive(Copy, Clone)]
pub(super) struct LowerSums(pub(super) [f64; 21]);

impl LowerSums {
    #[inline(always)]
    pub(super) fn add(&mut self, w: f64, j: &Vector6<f64>) {
        let j: [f64; 6] = (*j).into();
        // Written out (`triangle_products`): 21 independent adds with no iterator state
        // between them (about 0.34 M instructions a frame fewer than a loop over the
        // columns).
        let terms = triangle_products(j.map(|v| w * v), j);
        for (s, t) in self.0.iter_mut().zip(terms) {
            *s += t;
        }
    }

    /// The symmetric matrix, the upper triangle mirrored from the lower.
    pub(super) fn matrix(&self) -> Matrix6<f64> {
        let mut h = Matrix6::zeros();
        let mut sums = self.0.iter();
        for col in 0..6 {
            for row in col..6 {
                if let Some(&s) = sums.next() {
                    if let Some(v) = h.get_mut((row, col)) {
                        *v = s;
                    }
                    if let Some(v) = h.get_mut((col, row)) {
                        *v = s;
                    }
                }
            }
        }
        h
    }
}

/// Tuning of the pass, in units of a cell's footprint at the point's range (`ρ ·` the grid's
/// angular step), so that one setting holds from 1,200 m to the ground.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Gates {
    /// A match farther than this many footprints is no match.
    pub max_distance: f32,
    /// Huber's k, footprints.
    pub huber: f32,
}

/// The estimate `A` (frame k → frame k−1) as rotation matrix and translation, f32.
pub type Transform = (nalgebra::Matrix3<f32>, Vector3<f32>);

/// Accumulates one pass over every `stride`-th cell of `source` against `target`, both grids
/// of `sensor`: each point is matched in its projected cell and, with `search`, the eight
/// neighbours too (the first iterations, while the seed may be a cell off). The loop length
/// is the cell count over the stride.
pub fn accumulate(
    sensor: &SensorGrid,
    source: &Planes<'_>,
    target: &Planes<'_>,
    a: &Transform,
    stride: usize,
    gates: &Gates,
    search: bool,
) -> NormalEquations {
    // One loop per sensor kind and search mode, so that neither the grid's formula nor the
    // window is decided inside it (the same arithmetic in the same order as one loop).
    let pass = Pass {
        sensor,
        source,
        target,
        a,
        stride,
        gates,
    };
    let dims = sensor.dims();
    match (*sensor, search) {
        // The pinhole cell is two divisions: one sample at a time is faster than in chunks
        // (the lunar refinement took 1.41 ms in chunks against 1.35 ms: gathering the chunk
        // costs more than the vectorized cells save). The spinning cell's chain is long.
        (SensorGrid::Pinhole { focal, .. }, true) => {
            pass.run_each::<true>(|q| pinhole_cell(focal, dims, q))
        }
        (SensorGrid::Pinhole { focal, .. }, false) => {
            pass.run_each::<false>(|q| pinhole_cell(focal, dims, q))
        }
        (
            SensorGrid::Spinning {
                first_elevation_deg: e0,
                elevation_step_deg: de,
                ..
            },
            search,
        ) => {
            let cells = |q: &_, out: &mut _| chunk_cells::spinning(q, dims, e0, de, out);
            if search {
                pass.run_chunked::<true>(cells)
            } else {
                pass.run_chunked::<false>(cells)
            }
        }
    }
}

/// The inputs of one [`accumulate`] pass.
struct Pass<'s, 'g> {
    sensor: &'s SensorGrid,
    source: &'s Planes<'g>,
    target: &'s Planes<'g>,
    a: &'s Transform,
    stride: usize,
    gates: &'s Gates,
}

impl Pass<'_, '_> {
    /// A pass's start: the grid (rows, columns, angular step) and empty sums.
    #[inline(always)]
    fn start(&self) -> ((usize, usize, f32), NormalEquations, LowerSums) {
        let (rows, cols) = self.sensor.dims();
        let grid = (rows, cols, self.sensor.angular_step());
        (grid, NormalEquations::empty(), LowerSums([0.0; 21]))
    }

    /// The pass with the 3 × 3 search (`SEARCH`) or the cell alone on a spinning grid (its
    /// columns wrap), `cells` its formula for a chunk of points. The samples go a chunk at a
    /// time: moved into frame k−1, their cells computed together (vectorized,
    /// [`chunk_cells`]), then matched and summed one by one in order.
    #[inline(always)]
    fn run_chunked<const SEARCH: bool>(
        &self,
        cells: impl Fn(&[[f32; 3]; CHUNK], &mut Cells),
    ) -> NormalEquations {
        let (grid, mut out, mut h) = self.start();
        let (r_a, t_a) = self.a;
        let mut samples = (0..grid.0 * grid.1).step_by(self.stride.max(1));
        let (mut moved, mut lanes) = ([[0.0f32; 3]; CHUNK], Cells::new());
        loop {
            let mut count = 0;
            for slot in moved.iter_mut() {
                let Some(p) = samples.by_ref().find_map(|i| self.source.point(i)) else {
                    break;
                };
                out.sources += 1;
                let q = r_a * Vector3::new(p[0], p[1], p[2]) + t_a;
                *slot = [q.x, q.y, q.z];
                count += 1;
            }
            if count == 0 {
                break;
            }
            cells(&moved, &mut lanes);
            for ((q, &r), &c) in moved.iter().zip(&lanes.row).zip(&lanes.col).take(count) {
                if r != NO_CELL {
                    let q = Vector3::new(q[0], q[1], q[2]);
                    let cell = (r as usize, c as usize);
                    self.add_sample::<SEARCH, true>(&mut out, &mut h, grid, &q, cell);
                }
            }
            if count < CHUNK {
                break;
            }
        }
        out.h = h.matrix();
        out
    }

    /// The pass on a pinhole grid (its columns clamped), one sample at a time with the
    /// scalar `cell`.
    #[inline(always)]
    fn run_each<const SEARCH: bool>(
        &self,
        cell: impl Fn([f32; 3]) -> Option<(usize, usize)>,
    ) -> NormalEquations {
        let (grid, mut out, mut h) = self.start();
        let (r_a, t_a) = self.a;
        for i in (0..grid.0 * grid.1).step_by(self.stride.max(1)) {
            let Some(p) = self.source.point(i) else {
                continue;
            };
            out.sources += 1;
            let q = r_a * Vector3::new(p[0], p[1], p[2]) + t_a;
            if let Some(cell) = cell([q.x, q.y, q.z]) {
                self.add_sample::<SEARCH, false>(&mut out, &mut h, grid, &q, cell);
            }
        }
        out.h = h.matrix();
        out
    }

    /// One moved sample `q` in cell (`r`, `c`) of a grid of `rows × cols` cells `step`
    /// radians apart, whose columns wrap (`WRAPS`) or not: its match and its term.
    #[inline(always)]
    fn add_sample<const SEARCH: bool, const WRAPS: bool>(
        &self,
        out: &mut NormalEquations,
        h: &mut LowerSums,
        (rows, cols, step): (usize, usize, f32),
        q: &Vector3<f32>,
        (r, c): (usize, usize),
    ) {
        let gates = self.gates;
        let rho = q.norm();
        let footprint = rho * step;
        let gate2 = (gates.max_distance * footprint) * (gates.max_distance * footprint);
        let mut best: Option<(f32, [f32; 3], usize)> = None;
        let mut consider_point = |i: usize, m: [f32; 3]| {
            let (dx, dy, dz) = (q.x - m[0], q.y - m[1], q.z - m[2]);
            let d = dx * dx + dy * dy + dz * dz;
            if d <= gate2 && best.is_none_or(|b| d < b.0) {
                best = Some((d, m, i));
            }
        };
        // The window's rows (clamped at the grid's first and last).
        let (r0, r1) = (r.saturating_sub(1), (r + 1).min(rows - 1));
        if SEARCH && c >= 1 && c + 1 < cols {
            // Away from the first and last column, each window row is three cells in a
            // row, read as one run (the cells and the order of the general case below).
            for rr in r0..=r1 {
                let start = rr * cols + c - 1;
                let Some([x, y, z, nx]) = self.target.run3(start) else {
                    continue;
                };
                for k in 0..3 {
                    let at = |p: [f32; 3]| p.get(k).copied().unwrap_or(f32::NAN);
                    let (m, n) = ([at(x), at(y), at(z)], at(nx));
                    if !m[0].is_nan() && !n.is_nan() {
                        consider_point(start + k, m);
                    }
                }
            }
        } else if SEARCH {
            // At the first or last column: the cell and its neighbours, row by row
            // (wrapping on a spinning sensor; clamped on a pinhole, where a repeated
            // column is left out).
            let window: [usize; 3] = if WRAPS {
                [(c + cols - 1) % cols, c, (c + 1) % cols]
            } else {
                [c.saturating_sub(1), c, (c + 1).min(cols - 1)]
            };
            let window = if WRAPS {
                &window[..]
            } else {
                window
                    .get(usize::from(c == 0)..3 - usize::from(c + 1 == cols))
                    .unwrap_or(&[])
            };
            for rr in r0..=r1 {
                let row = rr * cols;
                for &cc in window {
                    if let Some(m) = self.target.point_with_normal(row + cc) {
                        consider_point(row + cc, m);
                    }
                }
            }
        } else if let Some(m) = self.target.point_with_normal(r * cols + c) {
            consider_point(r * cols + c, m);
        }
        let Some((_, m, best_cell)) = best else {
            return;
        };
        let n = self.target.normal(best_cell);
        let n = Vector3::new(n[0], n[1], n[2]);
        let res = f64::from(n.dot(&(q - Vector3::new(m[0], m[1], m[2]))));
        out.add_match(h, q, &n, res, gates.huber * footprint, rho);
    }
}

/// The Gauss–Newton normal equations of `source` registered against itself at the identity
/// (unit weights; each cell's own normal): the Hessian the registration has once aligned,
/// from the newer scan's geometry alone, so that it does not depend on how good the seed was.
/// It measures what the terrain can constrain.
pub fn self_hessian(sensor: &SensorGrid, source: &Planes<'_>, stride: usize) -> NormalEquations {
    let mut out = NormalEquations::empty();
    let mut h = LowerSums([0.0; 21]);
    for i in (0..sensor.cells()).step_by(stride.max(1)) {
        let Some((p, n)) = source.point_normal(i) else {
            continue;
        };
        let (p, n) = (
            Vector3::new(p[0], p[1], p[2]),
            Vector3::new(n[0], n[1], n[2]),
        );
        let j = jacobian(&p, &n);
        h.add(1.0, &j);
        out.weight += 1.0;
        out.range_sum += f64::from(p.norm());
        out.matched += 1;
    }
    out.h = h.matrix();
    out
}

/// The normalized Hessian: the rotation block scaled by the mean range (so rotation and
/// translation are both in metres), all divided by `Σ w`. For unit normals the translation
/// block's trace is 1, so its eigenvalues lie in [0, 1]: near 0 the registration cannot see
/// some motion (a flat plane: the two in-plane translations and the rotation about its
/// normal). `None` without a match or a positive mean range.
pub fn normalized_hessian(n: &NormalEquations) -> Option<Matrix6<f64>> {
    if n.matched == 0 || n.weight <= 0.0 {
        return None;
    }
    let mean_range = n.range_sum / f64::from(n.matched);
    if mean_range.is_nan() || mean_range <= 0.0 {
        return None;
    }
    let s = range_scaling(mean_range);
    Some(Matrix6::from_diagonal(&s) * n.h * Matrix6::from_diagonal(&s) / n.weight)
}

/// The Gauss–Newton step `δ = −H⁻¹ g` (Cholesky), `None` when H is not positive definite.
pub fn solve(n: &NormalEquations) -> Option<Vector6<f64>> {
    let chol = nalgebra::Cholesky::new(n.h)?;
    let d = -chol.solve(&n.g);
    d.iter().all(|v| v.is_finite()).then_some(d)
}

/// The Gauss–Newton step restricted to the directions the matches constrain (the solution
/// remapping of Zhang, Kaess and Singh, "On degeneracy of optimization-based state
/// estimation problems", ICRA 2016): in the normalized Hessian's eigenbasis
/// ([`normalized_hessian`], `Hₙ = V Λ Vᵀ`), the step keeps only the components whose
/// eigenvalue is at least `min_eigenvalue`, so that along the others the estimate stays at
/// its seed (the network's pose, which knows what the geometry does not). `min_eigenvalue`
/// 0 (or below): the full step, [`solve`].
pub fn solve_remapped(n: &NormalEquations, min_eigenvalue: f32) -> Option<Vector6<f64>> {
    if min_eigenvalue.is_nan() || min_eigenvalue <= 0.0 {
        return solve(n);
    }
    let hn = normalized_hessian(n)?;
    let s = range_scaling(n.range_sum / f64::from(n.matched));
    // Hₙ δ' = −S g / Σw with δ = S δ'.
    let rhs = s.component_mul(&n.g) / n.weight;
    let eigen = nalgebra::SymmetricEigen::new(hn);
    let mut d = Vector6::zeros();
    for (lambda, v) in eigen
        .eigenvalues
        .iter()
        .zip(eigen.eigenvectors.column_iter())
    {
        if *lambda >= f64::from(min_eigenvalue) {
            d -= v * (v.dot(&rhs) / lambda);
        }
    }
    let d = s.component_mul(&d);
    d.iter().all(|v| v.is_finite()).then_some(d)
}

/// `A ← exp(δ) A`: rotation by the axis-angle ω, then translation by v.
pub fn apply(a: &Transform, d: &Vector6<f64>) -> Transform {
    let w = Vector3::new(d[0] as f32, d[1] as f32, d[2] as f32);
    let v = Vector3::new(d[3] as f32, d[4] as f32, d[5] as f32);
    let r = nalgebra::Rotation3::new(w);
    (r.matrix() * a.0, r * a.1 + v)
}

#[cfg(test)]
mod tests {
    //! [`accumulate`] against the pass written plainly (the window's cells one by one, the
    //! first nearest within the gate kept), bit for bit, on both sensor kinds: random scans
    //! with holes, moved by about a cell, so that matches fall on the grids' edge rows and
    //! columns (and across the spinning grid's seam) as well as inside.
    use super::super::grid::build;
    use super::*;
    use proptest::prelude::*;

    /// The pass as the cells and the order of [`accumulate`]'s window define it.
    fn plain(pass: &Pass<'_, '_>, search: bool) -> NormalEquations {
        let Pass {
            sensor,
            source,
            target,
            a,
            stride,
            gates,
        } = *pass;
        let (rows, cols) = sensor.dims();
        let step = sensor.angular_step();
        let mut out = NormalEquations::empty();
        let mut h = LowerSums([0.0; 21]);
        for i in (0..rows * cols).step_by(stride) {
            let Some(p) = source.point(i) else {
                continue;
            };
            out.sources += 1;
            let q = a.0 * Vector3::new(p[0], p[1], p[2]) + a.1;
            let Some((r, c)) = sensor.cell([q.x, q.y, q.z]) else {
                continue;
            };
            let rho = q.norm();
            let footprint = rho * step;
            let gate2 = (gates.max_distance * footprint) * (gates.max_distance * footprint);
            let reach: i64 = if search { 1 } else { 0 };
            let mut best: Option<(f32, [f32; 3], [f32; 3])> = None;
            for rr in r as i64 - reach..=r as i64 + reach {
                for cc in c as i64 - reach..=c as i64 + reach {
                    let cc = if sensor.wraps() {
                        cc.rem_euclid(cols as i64)
                    } else {
                        cc
                    };
                    if rr < 0 || rr >= rows as i64 || cc < 0 || cc >= cols as i64 {
                        continue;
                    }
                    let Some((m, n)) = target.point_normal(rr as usize * cols + cc as usize) else {
                        continue;
                    };
                    let (dx, dy, dz) = (q.x - m[0], q.y - m[1], q.z - m[2]);
                    let d = dx * dx + dy * dy + dz * dz;
                    if d <= gate2 && best.is_none_or(|b| d < b.0) {
                        best = Some((d, m, n));
                    }
                }
            }
            let Some((_, m, n)) = best else {
                continue;
            };
            let n = Vector3::new(n[0], n[1], n[2]);
            let res = f64::from(n.dot(&(q - Vector3::new(m[0], m[1], m[2]))));
            out.add_match(&mut h, &q, &n, res, gates.huber * footprint, rho);
        }
        out.h = h.matrix();
        out
    }

    /// A scan of `sensor` over rolling ground: one return per cell where `keep` says so.
    fn scan(sensor: &SensorGrid, depth: &[f32], keep: &[bool]) -> std::vec::Vec<[f32; 3]> {
        let (rows, cols) = sensor.dims();
        let mut points = std::vec::Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                let i = r * cols + c;
                if !keep[i % keep.len()] {
                    continue;
                }
                let range = depth[i % depth.len()];
                let dir = match *sensor {
                    SensorGrid::Pinhole { focal, .. } => [
                        (c as f32 + 0.5 - cols as f32 / 2.0) / focal[0],
                        (r as f32 + 0.5 - rows as f32 / 2.0) / focal[1],
                        1.0,
                    ],
                    SensorGrid::Spinning {
                        first_elevation_deg: e0,
                        elevation_step_deg: de,
                        ..
                    } => {
                        let e = (e0 + de * r as f32).to_radians();
                        let az = core::f32::consts::TAU * c as f32 / cols as f32;
                        [e.cos() * az.cos(), e.cos() * az.sin(), e.sin()]
                    }
                };
                points.push(dir.map(|v| v * range));
            }
        }
        points
    }

    fn grid_of(sensor: &SensorGrid, points: &[[f32; 3]]) -> std::vec::Vec<f32> {
        let mut g = std::vec![0.0f32; sensor.cells() * super::super::grid::CELL_FLOATS];
        build(sensor, points, &mut g, None);
        g
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        #[test]
        fn the_pass_equals_the_window_cell_by_cell(
            spinning in any::<bool>(),
            depth in proptest::collection::vec(8.0f32..12.0, 97),
            keep_target in proptest::collection::vec(prop_oneof![5 => Just(true), 1 => Just(false)], 89),
            keep_source in proptest::collection::vec(prop_oneof![5 => Just(true), 1 => Just(false)], 83),
            angle in [-0.02f32..0.02, -0.02f32..0.02, -0.1f32..0.1],
            shift in [-0.3f32..0.3, -0.3f32..0.3, -0.3f32..0.3],
            stride in 1usize..4,
            search in any::<bool>(),
        ) {
            let sensor = if spinning {
                SensorGrid::Spinning {
                    rings: 8,
                    columns: 24,
                    first_elevation_deg: -15.0,
                    elevation_step_deg: 2.0,
                }
            } else {
                SensorGrid::Pinhole { width: 14, height: 11, focal: [12.0, 12.0] }
            };
            let target = grid_of(&sensor, &scan(&sensor, &depth, &keep_target));
            let moved: std::vec::Vec<f32> = depth.iter().map(|d| d * 1.01).collect();
            let source = grid_of(&sensor, &scan(&sensor, &moved, &keep_source));
            let (target, source) = (
                Planes::new(&target, sensor.cells()),
                Planes::new(&source, sensor.cells()),
            );
            let rotation = nalgebra::Rotation3::from_scaled_axis(Vector3::from(angle));
            let a: Transform = (*rotation.matrix(), Vector3::from(shift));
            let gates = Gates { max_distance: 3.0, huber: 0.1 };
            let got = accumulate(&sensor, &source, &target, &a, stride, &gates, search);
            let pass = Pass { sensor: &sensor, source: &source, target: &target, a: &a, stride, gates: &gates };
            let want = plain(&pass, search);
            prop_assert!(want.matched > 0);
            prop_assert_eq!((got.sources, got.matched), (want.sources, want.matched));
            let bits = |n: &NormalEquations| {
                let mut v: std::vec::Vec<u64> = n.h.iter().chain(n.g.iter()).map(|x| x.to_bits()).collect();
                v.extend([n.weight, n.weighted_sq, n.range_sum].map(f64::to_bits));
                v
            };
            prop_assert_eq!(bits(&got), bits(&want));
        }
    }
}
