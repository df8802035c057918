//! The documented pixel rules, the ring of frame images and the scale rules of RangeScaled.

use lidarpose_core::{Error, Normalization, ProjectionConfig, Projector};

fn small() -> ProjectionConfig {
    ProjectionConfig {
        plane_h: 8,
        plane_w: 4,
        depth_cells: 10,
        q_f: 2.0,
        ..ProjectionConfig::default()
    }
}

fn pixel(cfg: &ProjectionConfig, frame: &[f32], plane: usize, row: usize, col: usize) -> f32 {
    frame[plane * cfg.plane_len() + row * cfg.plane_w + col]
}

#[test]
fn one_point_lands_where_the_docs_say() {
    let cfg = small();
    let mut p = Projector::with_owned_storage(cfg).unwrap();
    // g = q_f · p = (1.2, -0.6, 2.4) cells.
    // XY: row ⌊1.2 + 4⌋ = 5, col ⌊-0.6 + 2⌋ = 1, depth ⌊2.4 + 5⌋ = 7 → (10 − 7) / 10.
    // XZ: row 5, col ⌊2.4 + 2⌋ = 4 → outside (W = 4).
    // YZ: row ⌊-0.6 + 4⌋ = 3, col 4 → outside.
    p.push(&[[0.6, -0.3, 1.2]]).unwrap();
    let r = p.push(&[[0.6, -0.3, 1.2]]).unwrap();
    assert_eq!(r.stats.plane_hits, [1, 0, 0]);
    assert_eq!(r.stats.used, 1);
    let frame = p.pair().unwrap().newer();
    assert_eq!(pixel(&cfg, frame, 0, 5, 1), 0.3);
    assert_eq!(frame.iter().filter(|&&v| v != 0.0).count(), 1);
}

#[test]
fn z_buffer_keeps_the_point_nearest_the_near_face() {
    let cfg = small();
    let mut p = Projector::with_owned_storage(cfg).unwrap();
    // Same XY pixel, depth cells 5 (z = 0) and 8 (z = 1.5): the smaller depth wins.
    p.push(&[[0.0, 0.0, 1.5], [0.0, 0.0, 0.0], [0.0, 0.0, 1.5]])
        .unwrap();
    let r = p.push(&[[0.0, 0.0, 0.0]]).unwrap();
    assert!(r.pair_ready);
    let pair = p.pair().unwrap();
    assert_eq!(pixel(&cfg, pair.older(), 0, 4, 2), 0.5);
    assert_eq!(pixel(&cfg, pair.newer(), 0, 4, 2), 0.5);
}

#[test]
fn pairs_follow_the_scans_and_each_scan_is_projected_once() {
    let cfg = small();
    let scans: Vec<Vec<[f32; 3]>> = (0..5)
        .map(|k| vec![[0.5 * k as f32 - 1.0, 0.2, 0.1 * k as f32]])
        .collect();
    let mut single = Projector::with_owned_storage(cfg).unwrap();
    let image_of = |scan: &[[f32; 3]]| {
        let mut q = Projector::with_owned_storage(cfg).unwrap();
        q.push(scan).unwrap();
        q.push(scan).unwrap();
        q.pair().unwrap().newer().to_vec()
    };
    let first = single.push(&scans[0]).unwrap();
    assert!(!first.pair_ready && single.pair().is_none());
    for k in 1..scans.len() {
        let r = single.push(&scans[k]).unwrap();
        assert!(r.pair_ready && !r.reprojected);
        assert_eq!(r.pair_scale, 1.0);
        let pair = single.pair().unwrap();
        assert_eq!(pair.older(), image_of(&scans[k - 1]).as_slice());
        assert_eq!(pair.newer(), image_of(&scans[k]).as_slice());
        let mut joined = vec![0.0; cfg.pair_len()];
        pair.copy_to(&mut joined).unwrap();
        assert_eq!(&joined[..cfg.frame_len()], pair.older());
        assert_eq!(&joined[cfg.frame_len()..], pair.newer());
        assert_eq!(pair.copy_to(&mut joined[1..]), Err(Error::BufferSize));
    }
}

#[test]
fn a_bad_scan_keeps_the_last_good_one_as_older() {
    let cfg = small();
    let mut p = Projector::with_owned_storage(cfg).unwrap();
    let a = [[0.5, 0.0, 0.0]];
    let b = [[-0.5, 0.0, 0.0]];
    p.push(&a).unwrap();
    p.push(&b).unwrap();
    let expected_older = p.pair().unwrap().newer().to_vec();
    assert_eq!(p.push(&[]), Err(Error::EmptyScan));
    assert!(p.pair().is_none());
    assert_eq!(
        p.push(&[[f32::NAN, 0.0, 0.0], [100.0, 0.0, 0.0]]),
        Err(Error::NoValidPoints)
    );
    let s = p.last_stats();
    assert_eq!(
        (s.input, s.non_finite, s.outside_window, s.used),
        (2, 1, 1, 0)
    );
    p.push(&a).unwrap();
    assert_eq!(p.pair().unwrap().older(), expected_older.as_slice());
    p.reset();
    assert!(!p.push(&a).unwrap().pair_ready);
}

#[test]
fn capacity_is_enforced_and_counted() {
    let cfg = ProjectionConfig {
        max_points: 2,
        ..small()
    };
    let mut p = Projector::with_owned_storage(cfg).unwrap();
    let r = p
        .push(&[[0.0; 3], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0]])
        .unwrap();
    assert_eq!(
        (r.stats.input, r.stats.used, r.stats.over_capacity),
        (3, 2, 1)
    );
}

#[test]
fn bad_configs_and_storage_are_refused() {
    let bad = [
        ProjectionConfig {
            plane_h: 0,
            ..small()
        },
        ProjectionConfig {
            q_f: f32::NAN,
            ..small()
        },
        ProjectionConfig {
            q_f: -1.0,
            ..small()
        },
        ProjectionConfig {
            centre: [0.0, f32::INFINITY, 0.0],
            ..small()
        },
        ProjectionConfig {
            max_points: 0,
            ..small()
        },
        ProjectionConfig {
            normalization: Normalization::RangeScaled { hysteresis: 1.0 },
            ..small()
        },
    ];
    for cfg in bad {
        assert_eq!(cfg.validate(), Err(Error::InvalidConfig), "{cfg:?}");
        assert!(Projector::with_owned_storage(cfg).is_err());
    }
    let cfg = small();
    let mut short = vec![0.0; cfg.storage_len() - 1];
    assert!(matches!(
        Projector::new(cfg, short.as_mut_slice()),
        Err(Error::BufferSize)
    ));
    // Caller-provided, fixed storage works as well as owned.
    let mut storage = [0.0f32; 2 * 3 * 8 * 4];
    let mut p = Projector::new(cfg, &mut storage[..]).unwrap();
    p.push(&[[0.0; 3]]).unwrap();
}

fn nadir_cloud(range: f32) -> Vec<[f32; 3]> {
    (0..200)
        .map(|i| {
            let (u, v) = ((i % 20) as f32 / 20.0 - 0.5, (i / 20) as f32 / 10.0 - 0.5);
            [u * 0.3 * range, v * 0.3 * range, range * (1.0 + 0.01 * u)]
        })
        .collect()
}

#[test]
fn range_scaled_pairs_use_the_older_frames_scale() {
    let cfg = ProjectionConfig {
        q_f: 100.0,
        centre: [0.0, 0.0, 1.0],
        normalization: Normalization::RangeScaled { hysteresis: 0.0 },
        ..ProjectionConfig::default()
    };
    let mut p = Projector::with_owned_storage(cfg).unwrap();
    let ranges = [1000.0f32, 900.0, 800.0];
    let mut measured = vec![];
    for (k, &r) in ranges.iter().enumerate() {
        let report = p.push(&nadir_cloud(r)).unwrap();
        measured.push(report.measured_scale);
        assert!((report.measured_scale / r - 1.0).abs() < 0.01);
        if k > 0 {
            // Both frames at the older frame's scale; the new one re-projected at its own.
            assert_eq!(report.pair_scale, measured[k - 1]);
            assert_eq!(p.pair().unwrap().scale(), measured[k - 1]);
            assert!(report.reprojected);
            assert_eq!(report.carried_scale, measured[k]);
        }
    }
    // The older image of the last pair is scan 1 at its own scale, as a fresh projector
    // that saw scan 1 first would make it.
    let mut fresh = Projector::with_owned_storage(cfg).unwrap();
    fresh.push(&nadir_cloud(900.0)).unwrap();
    fresh.push(&nadir_cloud(800.0)).unwrap();
    assert_eq!(p.pair().unwrap().older(), fresh.pair().unwrap().older());
}

#[test]
fn hysteresis_holds_the_scale_and_skips_the_second_projection() {
    let cfg = ProjectionConfig {
        q_f: 100.0,
        centre: [0.0, 0.0, 1.0],
        normalization: Normalization::RangeScaled { hysteresis: 0.05 },
        ..ProjectionConfig::default()
    };
    let mut p = Projector::with_owned_storage(cfg).unwrap();
    let s0 = p.push(&nadir_cloud(1000.0)).unwrap().carried_scale;
    let r1 = p.push(&nadir_cloud(980.0)).unwrap(); // within 5 %: scale held
    assert!(!r1.reprojected);
    assert_eq!((r1.pair_scale, r1.carried_scale), (s0, s0));
    let r2 = p.push(&nadir_cloud(900.0)).unwrap(); // 10 % away: the scale steps
    assert!(r2.reprojected);
    assert_eq!(r2.pair_scale, s0);
    assert!((r2.carried_scale / 900.0 - 1.0).abs() < 0.01);
}

#[test]
fn constant_cost_changes_no_pair_and_no_report() {
    let cfg = ProjectionConfig {
        q_f: 100.0,
        centre: [0.0, 0.0, 1.0],
        normalization: Normalization::RangeScaled { hysteresis: 0.05 },
        ..ProjectionConfig::default()
    };
    let mut plain = Projector::with_owned_storage(cfg).unwrap();
    let mut constant = Projector::with_owned_storage(cfg).unwrap();
    constant.set_constant_cost(true);
    // Held, held, stepped, held, a bad scan, held: every path of the ring.
    for r in [1000.0f32, 990.0, 980.0, 900.0, 890.0, f32::NAN, 880.0] {
        let scan = nadir_cloud(r);
        assert_eq!(plain.push(&scan), constant.push(&scan), "range {r}");
        match (plain.pair(), constant.pair()) {
            (Some(a), Some(b)) => {
                assert_eq!(
                    (a.older(), a.newer(), a.scale()),
                    (b.older(), b.newer(), b.scale())
                )
            }
            (a, b) => assert_eq!(a.is_none(), b.is_none()),
        }
    }
}

#[test]
fn degenerate_scales_are_errors() {
    let cfg = ProjectionConfig {
        normalization: Normalization::RangeScaled { hysteresis: 0.0 },
        ..small()
    };
    let mut p = Projector::with_owned_storage(cfg).unwrap();
    assert_eq!(p.push(&[[0.0; 3]; 5]), Err(Error::DegenerateScale));
    assert_eq!(p.push(&[[f32::NAN; 3]; 5]), Err(Error::NoValidPoints));
    // 1e30 is finite: its range squared is formed in f64, so it does not overflow.
    assert!(p.push(&[[1e30, 0.0, 0.0]]).is_ok());
}

#[test]
fn points_just_inside_the_window_edge_land_on_the_last_cell() {
    // |g| is just below H/2 = 64, and g + 64 rounds up to exactly 128 in f32: the point is
    // inside, so it must land in row 127 (not outside, not in the next row's pixel).
    let cfg = ProjectionConfig {
        q_f: 1.0,
        plane_h: 128,
        plane_w: 128,
        depth_cells: 128,
        ..ProjectionConfig::default()
    };
    let edge = f32::from_bits(64.0f32.to_bits() - 1);
    assert_eq!(edge + 64.0, 128.0);
    let mut p = Projector::with_owned_storage(cfg).unwrap();
    for point in [[edge, 0.0, 0.0], [0.0, edge, 0.0], [0.0, 0.0, edge]] {
        p.reset();
        p.push(&[point]).unwrap();
        let r = p.push(&[point]).unwrap();
        assert_eq!(r.stats.plane_hits, [1, 1, 1], "{point:?}");
        let frame = p.pair().unwrap().newer();
        let lit: Vec<(usize, f32)> = frame
            .iter()
            .enumerate()
            .filter(|(_, &v)| v > 0.0)
            .map(|(i, &v)| (i, v))
            .collect();
        assert_eq!(lit.len(), 3, "one pixel per plane for {point:?}");
        for (i, v) in lit {
            let (plane, rest) = (i / cfg.plane_len(), i % cfg.plane_len());
            let (row, col) = (rest / cfg.plane_w, rest % cfg.plane_w);
            assert!(row == 64 || row == 127, "plane {plane} row {row}");
            assert!(col == 64 || col == 127, "plane {plane} col {col}");
            // On the far face the quantized depth is the last cell: value 1/D, not 0.
            assert!(v >= 1.0 / 128.0);
        }
    }
}
