//! Property tests of the projection (paper eq. 4–6) and its ring.

use lidarpose_core::{Error, Modality, Normalization, ProjectionConfig, Projector};
use proptest::prelude::*;

fn projector(cfg: ProjectionConfig) -> Projector<Vec<f32>> {
    Projector::with_owned_storage(cfg).expect("valid config")
}

/// The three planes of a stacked frame image.
fn planes(cfg: &ProjectionConfig, frame: &[f32]) -> [Vec<f32>; 3] {
    let n = cfg.plane_len();
    [0, 1, 2].map(|p| frame[p * n..(p + 1) * n].to_vec())
}

fn transpose(plane: &[f32], rows: usize, cols: usize) -> Vec<f32> {
    let mut out = vec![0.0; plane.len()];
    for r in 0..rows {
        for c in 0..cols {
            out[c * rows + r] = plane[r * cols + c];
        }
    }
    out
}

/// Coordinates including the values that break naive code.
fn any_coord() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -20.0f32..20.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(1e30f32),
        1 => Just(-1e30f32),
        1 => Just(f32::MAX),
        1 => Just(0.0f32),
        1 => Just(-0.0f32),
        1 => Just(f32::MIN_POSITIVE),
    ]
}

fn any_config() -> impl Strategy<Value = ProjectionConfig> {
    (
        1usize..40,
        1usize..40,
        1usize..40,
        prop_oneof![Just(0.01f32), Just(1.0), Just(20.0), Just(1e6)],
        prop::array::uniform3(-5.0f32..5.0),
        prop_oneof![
            Just(Normalization::Metric),
            (0.0f32..0.5).prop_map(|hysteresis| Normalization::RangeScaled { hysteresis }),
        ],
        any::<bool>(),
        1usize..64,
    )
        .prop_map(
            |(h, w, d, q_f, centre, normalization, quantize_depth, max_points)| ProjectionConfig {
                plane_h: h,
                plane_w: w,
                depth_cells: d,
                q_f,
                centre,
                normalization,
                quantize_depth,
                max_points,
                modality: Modality::Depth,
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// No input panics; counts always add up; images hold 0 (empty) or values in (0, 1];
    /// a failed call leaves the projector usable.
    #[test]
    fn no_input_panics(
        cfg in any_config(),
        scans in prop::collection::vec(
            prop::collection::vec(prop::array::uniform3(any_coord()), 0..80), 1..5),
    ) {
        let mut p = projector(cfg);
        let good: Vec<[f32; 3]> = vec![cfg.centre; 3];
        for scan in &scans {
            match p.push(scan) {
                Ok(report) => {
                    let s = report.stats;
                    prop_assert_eq!(s.used + s.non_finite + s.outside_window + s.over_capacity, s.input);
                    prop_assert!(s.used > 0);
                    prop_assert_eq!(report.pair_ready, p.pair().is_some());
                    if let Some(pair) = p.pair() {
                        prop_assert_eq!(pair.scale(), report.pair_scale);
                        for &v in pair.older().iter().chain(pair.newer()) {
                            prop_assert!(v == 0.0 || (v > 0.0 && v <= 1.0), "pixel {}", v);
                        }
                        // A plane that counted hits shows at least one, at most that many.
                        for (plane, &hits) in planes(&cfg, pair.newer()).iter().zip(&s.plane_hits) {
                            let lit = plane.iter().filter(|&&v| v > 0.0).count();
                            prop_assert!(lit <= hits as usize && (hits == 0) == (lit == 0),
                                "{} pixels lit for {} hits", lit, hits);
                        }
                    }
                }
                Err(e) => {
                    prop_assert!(matches!(e, Error::EmptyScan | Error::NoValidPoints | Error::DegenerateScale));
                    prop_assert!(p.pair().is_none());
                    let s = p.last_stats();
                    prop_assert_eq!(s.input as usize, scan.len());
                }
            }
        }
        // Still usable: a scan at the window centre always lands (Metric), or at least
        // gives a clean status.
        let r = p.push(&good);
        if cfg.normalization == Normalization::Metric {
            prop_assert!(r.is_ok());
        }
    }

    /// Metric: translating the cloud by whole cells (t / q_f) shifts every plane by exactly
    /// that many pixels along its rows and columns and its depth index by the depth axis'
    /// shift.
    #[test]
    fn whole_cell_translation_shifts_pixels(
        cells in prop::collection::vec(
            (prop::array::uniform3(-10i32..10), prop::array::uniform3(0.1f32..0.9)), 1..200),
        shift in prop::array::uniform3(-5i32..=5),
        quantize_depth in any::<bool>(),
    ) {
        let cfg = ProjectionConfig { plane_h: 40, plane_w: 32, depth_cells: 36,
            quantize_depth, ..ProjectionConfig::default() };
        let q = cfg.q_f;
        let cloud: Vec<[f32; 3]> = cells.iter().map(|(n, f)| {
            [0, 1, 2].map(|a| (n[a] as f32 + f[a]) / q)
        }).collect();
        let moved: Vec<[f32; 3]> = cells.iter().map(|(n, f)| {
            [0, 1, 2].map(|a| ((n[a] + shift[a]) as f32 + f[a]) / q)
        }).collect();
        let mut a = projector(cfg);
        let mut b = projector(cfg);
        a.push(&cloud).unwrap();
        b.push(&moved).unwrap();
        a.push(&cloud).unwrap();
        b.push(&moved).unwrap();
        let (pa, pb) = (a.pair().unwrap(), b.pair().unwrap());
        let (ia, ib) = (planes(&cfg, pa.newer()), planes(&cfg, pb.newer()));
        // (row axis, column axis, depth axis) per plane, as documented.
        let axes = [(0, 1, 2), (0, 2, 1), (1, 2, 0)];
        let d = cfg.depth_cells as f32;
        for (p, &(ra, ca, da)) in axes.iter().enumerate() {
            let (dr, dc, dd) = (shift[ra], shift[ca], shift[da]);
            for r in 0..cfg.plane_h as i32 {
                for c in 0..cfg.plane_w as i32 {
                    let got = ib[p][(r * cfg.plane_w as i32 + c) as usize];
                    let (r0, c0) = (r - dr, c - dc);
                    let inside = r0 >= 0 && r0 < cfg.plane_h as i32 && c0 >= 0 && c0 < cfg.plane_w as i32;
                    let src = if inside { ia[p][(r0 * cfg.plane_w as i32 + c0) as usize] } else { 0.0 };
                    if src == 0.0 {
                        prop_assert_eq!(got, 0.0, "plane {} pixel ({}, {})", p, r, c);
                    } else {
                        // value = (D − depth) / D, so a depth shift of dd cells lowers it by dd / D.
                        let expected = src - dd as f32 / d;
                        prop_assert!((got - expected).abs() < 1e-5,
                            "plane {} pixel ({}, {}): {} vs {}", p, r, c, got, expected);
                    }
                }
            }
        }
    }

    /// RangeScaled: scaling the whole cloud by λ leaves both images of the pair unchanged
    /// (bit for bit for powers of two) and scales the pair's scale by λ.
    #[test]
    fn range_scaled_images_are_scale_invariant(
        cloud in prop::collection::vec((-0.2f32..0.2, -0.2f32..0.2, 5.0f32..6.0), 50..400),
        step in prop::array::uniform3(-0.05f32..0.05),
        exponent in -12i32..12,
        hysteresis in prop_oneof![Just(0.0f32), Just(0.05)],
    ) {
        let cfg = ProjectionConfig {
            q_f: 200.0,
            centre: [0.0, 0.0, 1.0],
            normalization: Normalization::RangeScaled { hysteresis },
            quantize_depth: false,
            ..ProjectionConfig::default()
        };
        let first: Vec<[f32; 3]> = cloud.iter().map(|&(x, y, z)| [x * z, y * z, z]).collect();
        let second: Vec<[f32; 3]> = first.iter()
            .map(|p| [p[0] + step[0], p[1] + step[1], p[2] + step[2] * 10.0]).collect();
        let lambda = 2f32.powi(exponent);
        let scaled = |c: &[[f32; 3]]| -> Vec<[f32; 3]> { c.iter().map(|p| p.map(|v| v * lambda)).collect() };
        let mut a = projector(cfg);
        let mut b = projector(cfg);
        a.push(&first).unwrap();
        b.push(&scaled(&first)).unwrap();
        let ra = a.push(&second).unwrap();
        let rb = b.push(&scaled(&second)).unwrap();
        prop_assert_eq!(rb.pair_scale, ra.pair_scale * lambda);
        prop_assert_eq!(ra.reprojected, rb.reprojected);
        let (pa, pb) = (a.pair().unwrap(), b.pair().unwrap());
        prop_assert!(pa.older().iter().any(|&v| v > 0.0));
        prop_assert_eq!(pa.older(), pb.older());
        prop_assert_eq!(pa.newer(), pb.newer());
    }

    /// The same for any λ: only points within rounding of a cell edge may change pixel.
    #[test]
    fn range_scaled_images_nearly_invariant_for_any_scale(
        cloud in prop::collection::vec((-0.2f32..0.2, -0.2f32..0.2, 5.0f32..6.0), 50..400),
        lambda in 0.01f32..100.0,
    ) {
        // Cell edges at the axes and at normalized range 1 would put the on-axis points
        // and the median point exactly on an edge, where f32 rounding of λ decides the
        // cell: the centre is moved by half a cell so that such points sit mid-cell.
        let half = 0.5 / 200.0;
        let cfg = ProjectionConfig {
            q_f: 200.0,
            centre: [half, half, 1.0 + half],
            normalization: Normalization::RangeScaled { hysteresis: 0.0 },
            ..ProjectionConfig::default()
        };
        let first: Vec<[f32; 3]> = cloud.iter().map(|&(x, y, z)| [x * z, y * z, z]).collect();
        let scaled: Vec<[f32; 3]> = first.iter().map(|p| p.map(|v| v * lambda)).collect();
        let mut a = projector(cfg);
        let mut b = projector(cfg);
        a.push(&first).unwrap();
        b.push(&scaled).unwrap();
        a.push(&first).unwrap();
        b.push(&scaled).unwrap();
        let (pa, pb) = (a.pair().unwrap(), b.pair().unwrap());
        prop_assert!(((pb.scale() / pa.scale()) / lambda - 1.0).abs() < 1e-6);
        let occupied = pa.newer().iter().filter(|&&v| v > 0.0).count();
        let differ = pa.newer().iter().zip(pb.newer()).filter(|(x, y)| x != y).count();
        // f32 rounding moves a normalized coordinate by up to ~1e-4 cells, so a point flips
        // cell with probability ~1e-4 per axis; a wrong scale moves nearly every pixel.
        prop_assert!(differ <= (occupied / 20).max(2), "{} of {} pixels differ", differ, occupied);
    }

    /// Swapping y and z exchanges the XY and XZ planes exactly (any H, W) and transposes YZ
    /// (square planes). Swapping x and y (square) exchanges XZ and YZ and transposes XY.
    /// Swapping x and z (square) turns XY, XZ, YZ into the transposes of YZ, XZ, XY.
    #[test]
    fn swapping_axes_permutes_planes(
        cloud in prop::collection::vec(prop::array::uniform3(-1.2f32..1.2), 1..300),
        side in 8usize..48,
    ) {
        let general = ProjectionConfig { plane_h: 48, plane_w: 20, depth_cells: 20, ..ProjectionConfig::default() };
        let square = ProjectionConfig { plane_h: side, plane_w: side, depth_cells: side, ..ProjectionConfig::default() };
        let image = |cfg: ProjectionConfig, pts: &[[f32; 3]]| -> Option<[Vec<f32>; 3]> {
            let mut p = projector(cfg);
            p.push(pts).ok()?;
            p.push(pts).ok()?;
            Some(planes(&cfg, p.pair()?.newer()))
        };
        let swap = |i: usize, j: usize| -> Vec<[f32; 3]> {
            cloud.iter().map(|p| { let mut q = *p; q.swap(i, j); q }).collect()
        };
        if let (Some(o), Some(s)) = (image(general, &cloud), image(general, &swap(1, 2))) {
            prop_assert_eq!(&s[0], &o[1]);
            prop_assert_eq!(&s[1], &o[0]);
        }
        if let (Some(o), Some(s)) = (image(square, &cloud), image(square, &swap(1, 2))) {
            prop_assert_eq!(&s[2], &transpose(&o[2], side, side));
        }
        if let (Some(o), Some(s)) = (image(square, &cloud), image(square, &swap(0, 1))) {
            prop_assert_eq!(&s[0], &transpose(&o[0], side, side));
            prop_assert_eq!(&s[1], &o[2]);
            prop_assert_eq!(&s[2], &o[1]);
        }
        if let (Some(o), Some(s)) = (image(square, &cloud), image(square, &swap(0, 2))) {
            prop_assert_eq!(&s[0], &transpose(&o[2], side, side));
            prop_assert_eq!(&s[1], &transpose(&o[1], side, side));
            prop_assert_eq!(&s[2], &transpose(&o[0], side, side));
        }
    }
}
