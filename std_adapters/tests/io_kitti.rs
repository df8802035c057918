//! KITTI odometry layout: `.bin` scans, `poses.txt`, `times.txt`, `calib.txt`, sequences.

use lidarpose_std::io::kitti::{KittiCalib, KittiSequence, KittiSequenceWriter};
use lidarpose_std::io::{
    format_kitti_pose, read_kitti_poses, read_times, read_velodyne_bin, write_velodyne_bin, IoError,
};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::path::PathBuf;

/// A fresh, empty folder for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("io_kitti_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn pose(i: usize) -> Isometry3<f64> {
    let k = i as f64;
    Isometry3::from_parts(
        Translation3::new(1.25 * k, -0.1 * k, 1e-7 * k + 3.0),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.3 + 0.1 * k, -1.1, 2.0 * k)),
    )
}

fn assert_pose_close(a: &Isometry3<f64>, b: &Isometry3<f64>, tol: f64) {
    assert_eq!(a.translation, b.translation, "translations differ");
    let angle = a.rotation.angle_to(&b.rotation);
    assert!(angle <= tol, "rotations differ by {angle:e} rad");
}

fn points(n: usize) -> Vec<[f32; 4]> {
    (0..n)
        .map(|i| {
            let k = i as f32;
            [k * 0.5, -k, 1e-30 * k, k / 7.0]
        })
        .collect()
}

#[test]
fn bin_round_trip_is_bit_exact_including_nan_and_signed_zero() {
    let dir = scratch("bin_round_trip");
    let path = dir.join("000000.bin");
    let mut pts = points(100);
    pts.push([f32::NAN, f32::INFINITY, -0.0, f32::MIN_POSITIVE]);
    write_velodyne_bin(&path, &pts).unwrap();
    assert_eq!(std::fs::metadata(&path).unwrap().len(), 16 * 101);
    assert!(!dir.join("000000.bin.partial").exists());
    let back = read_velodyne_bin(&path).unwrap();
    let bits = |v: &[[f32; 4]]| -> Vec<u32> { v.iter().flatten().map(|f| f.to_bits()).collect() };
    assert_eq!(bits(&back), bits(&pts));
    // The layout is little-endian x, y, z, intensity.
    let raw = std::fs::read(&path).unwrap();
    assert_eq!(raw[16..20], 0.5f32.to_le_bytes());
    assert_eq!(raw[20..24], (-1.0f32).to_le_bytes());
}

#[test]
fn empty_bin_reads_as_no_points() {
    let dir = scratch("empty_bin");
    let path = dir.join("e.bin");
    write_velodyne_bin(&path, &[]).unwrap();
    assert!(read_velodyne_bin(&path).unwrap().is_empty());
}

#[test]
fn truncated_bin_is_an_error_with_its_length() {
    let dir = scratch("truncated_bin");
    let path = dir.join("t.bin");
    write_velodyne_bin(&path, &points(3)).unwrap();
    let mut raw = std::fs::read(&path).unwrap();
    assert_eq!(raw.len(), 48);
    raw.truncate(33);
    std::fs::write(&path, &raw).unwrap();
    match read_velodyne_bin(&path) {
        Err(IoError::Truncated {
            len, record_size, ..
        }) => {
            assert_eq!((len, record_size), (33, 16));
        }
        other => panic!("expected Truncated, got {other:?}"),
    }
    let msg = read_velodyne_bin(&path).unwrap_err().to_string();
    assert!(msg.contains("33 bytes") && msg.contains("t.bin"), "{msg}");
}

#[test]
fn missing_file_error_names_the_path() {
    let dir = scratch("missing");
    let err = read_velodyne_bin(&dir.join("nope.bin")).unwrap_err();
    assert!(matches!(err, IoError::Io { .. }), "{err:?}");
    assert!(err.to_string().contains("nope.bin"), "{err}");
}

#[test]
fn kitti_pose_line_is_row_major_r_t() {
    let p = Isometry3::from_parts(
        Translation3::new(1.0, 2.0, 3.5),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2),
    );
    let line = format_kitti_pose(&p);
    let v: Vec<f64> = line.split(' ').map(|s| s.parse().unwrap()).collect();
    assert_eq!(v.len(), 12);
    let expected = [0.0, -1.0, 0.0, 1.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 1.0, 3.5];
    for (a, b) in v.iter().zip(expected) {
        assert!((a - b).abs() < 1e-15, "{line}");
    }
    assert_eq!(
        format_kitti_pose(&Isometry3::translation(1.0, 2.0, 3.0)),
        "1 0 0 1 0 1 0 2 0 0 1 3"
    );
}

#[test]
fn kitti_poses_round_trip() {
    let dir = scratch("poses_round_trip");
    let path = dir.join("poses.txt");
    let poses: Vec<_> = (0..20).map(pose).collect();
    let text: String = poses.iter().map(|p| format_kitti_pose(p) + "\n").collect();
    std::fs::write(&path, text).unwrap();
    let back = read_kitti_poses(&path).unwrap();
    assert_eq!(back.len(), poses.len());
    for (a, b) in back.iter().zip(&poses) {
        assert_pose_close(a, b, 1e-15);
    }
}

#[test]
fn kitti_style_six_digit_poses_are_reorthonormalized() {
    // The first two lines of KITTI odometry ground truth 00.txt (7 significant digits).
    let dir = scratch("six_digits");
    let path = dir.join("00.txt");
    std::fs::write(
        &path,
        "1.000000e+00 9.043680e-12 2.326809e-11 5.551115e-17 9.043683e-12 1.000000e+00 \
         2.392370e-10 3.330669e-16 2.326810e-11 2.392370e-10 9.999999e-01 -4.440892e-16\n\
         \n\
         9.999978e-01 5.272628e-04 -2.066935e-03 -4.690294e-02 -5.296506e-04 9.999992e-01 \
         -1.154865e-03 -2.839928e-02 2.066324e-03 1.155958e-03 9.999971e-01 8.586941e-01\n",
    )
    .unwrap();
    let poses = read_kitti_poses(&path).unwrap();
    assert_eq!(poses.len(), 2, "the blank line is skipped");
    let r: Matrix3<f64> = poses[1].rotation.to_rotation_matrix().into_inner();
    assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
    assert!((r[(0, 2)] - -2.066935e-03).abs() < 1e-6);
    assert_eq!(poses[1].translation.vector.z, 8.586941e-01);
}

#[test]
fn malformed_pose_lines_are_rejected_with_line_numbers() {
    let dir = scratch("malformed_poses");
    let path = dir.join("poses.txt");
    let good = format_kitti_pose(&pose(1));
    let cases: [(&str, &str); 5] = [
        ("1 0 0 0 0 1 0 0 0 0 1", "expected 12 numbers, found 11"),
        ("1 0 0 0 0 1 0 0 0 0 1 0 7", "expected 12 numbers, found 13"),
        ("1 0 0 0 0 1 0 0 0 0 x 0", "`x` is not a number"),
        ("2 0 0 0 0 2 0 0 0 0 2 0", "not a rotation"),
        ("1 0 0 0 0 1 0 0 0 0 -1 0", "reflection"),
    ];
    for (bad, why) in cases {
        std::fs::write(&path, format!("{good}\n{good}\n{bad}\n{good}\n")).unwrap();
        match read_kitti_poses(&path) {
            Err(IoError::Malformed { line, msg, .. }) => {
                assert_eq!(line, 3, "{bad}");
                assert!(msg.contains(why), "{bad}: {msg}");
            }
            other => panic!("{bad}: expected Malformed, got {other:?}"),
        }
    }
    std::fs::write(&path, "1 0 0 0 0 1 0 0 0 0 1 NaN\n").unwrap();
    let err = read_kitti_poses(&path).unwrap_err().to_string();
    assert!(err.contains(":1:") && err.contains("not finite"), "{err}");
}

#[test]
fn times_read_and_reject_extra_fields() {
    let dir = scratch("times");
    let path = dir.join("times.txt");
    std::fs::write(&path, "0.000000e+00\n1.036742e-01\r\n2.072093e-01\n\n").unwrap();
    assert_eq!(read_times(&path).unwrap(), vec![0.0, 0.1036742, 0.2072093]);
    std::fs::write(&path, "0.0\n0.1 0.2\n").unwrap();
    match read_times(&path) {
        Err(IoError::Malformed { line: 2, msg, .. }) => assert!(msg.contains("found 2"), "{msg}"),
        other => panic!("expected Malformed at line 2, got {other:?}"),
    }
}

fn calib() -> KittiCalib {
    KittiCalib {
        entries: vec![
            (
                "P0".into(),
                vec![718.856, 0.0, 607.1928, 0.0, 0.0, 718.856, 185.2157, 0.0],
            ),
            (
                "Tr".into(),
                vec![4.276802385584e-04, -9.999672484946e-01, 1e-300],
            ),
            ("Empty".into(), vec![]),
        ],
    }
}

#[test]
fn calib_round_trip_and_errors() {
    let dir = scratch("calib");
    let path = dir.join("calib.txt");
    calib().write(&path).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("P0: 718.856 0 607.1928 "), "{text}");
    let back = KittiCalib::read(&path).unwrap();
    assert_eq!(back, calib());
    assert_eq!(back.get("Tr").unwrap()[2], 1e-300);
    assert!(back.get("P1").is_none());

    std::fs::write(&path, "P0: 1 2 3\nP1 1 2 3\n").unwrap();
    assert!(matches!(
        KittiCalib::read(&path),
        Err(IoError::Malformed { line: 2, .. })
    ));
    std::fs::write(&path, "P0: 1 2 3\nP0: 4\n").unwrap();
    assert!(matches!(
        KittiCalib::read(&path),
        Err(IoError::Malformed { line: 2, .. })
    ));
    std::fs::write(&path, "P0: 1 two 3\n").unwrap();
    assert!(matches!(
        KittiCalib::read(&path),
        Err(IoError::Malformed { line: 1, .. })
    ));

    let bad_key = KittiCalib {
        entries: vec![("P 0".into(), vec![1.0])],
    };
    assert!(matches!(bad_key.write(&path), Err(IoError::InvalidData(_))));
    let non_finite = KittiCalib {
        entries: vec![("P0".into(), vec![f64::NAN])],
    };
    assert!(matches!(
        non_finite.write(&path),
        Err(IoError::InvalidData(_))
    ));
}

#[test]
fn sequence_write_then_read() {
    let dir = scratch("sequence").join("00");
    let mut w = KittiSequenceWriter::create(&dir, &calib()).unwrap();
    let times = [0.0, 0.1036742, 0.2072093];
    for (i, t) in times.iter().enumerate() {
        w.push(*t, &points(10 + i), &pose(i)).unwrap();
        assert_eq!(w.frames(), i + 1);
    }
    assert_eq!(w.finish().unwrap(), 3);

    for name in ["000000.bin", "000001.bin", "000002.bin"] {
        assert!(dir.join("velodyne").join(name).is_file(), "{name}");
    }
    let seq = KittiSequence::open(&dir).unwrap();
    assert_eq!(seq.len(), 3);
    assert_eq!(seq.times, times);
    assert_eq!(seq.calib.as_ref().unwrap(), &calib());
    let poses = seq.poses.as_ref().unwrap();
    assert_eq!(poses.len(), 3);
    for (i, p) in poses.iter().enumerate() {
        assert_eq!(seq.scan(i).unwrap(), points(10 + i));
        assert_pose_close(p, &pose(i), 1e-15);
    }
    assert!(matches!(seq.scan(3), Err(IoError::InvalidData(_))));

    // Never overwrite an existing sequence.
    let again = KittiSequenceWriter::create(&dir, &calib());
    assert!(
        matches!(again, Err(IoError::Inconsistent { .. })),
        "{:?}",
        again.err()
    );
    assert_eq!(KittiSequence::open(&dir).unwrap().len(), 3);

    // poses.txt is optional when reading.
    std::fs::remove_file(dir.join("poses.txt")).unwrap();
    assert!(KittiSequence::open(&dir).unwrap().poses.is_none());
}

#[test]
fn sequence_counts_must_agree() {
    let dir = scratch("sequence_counts");
    let mut w = KittiSequenceWriter::create(&dir, &KittiCalib::default()).unwrap();
    for i in 0..3 {
        w.push(i as f64, &points(4), &pose(i)).unwrap();
    }
    w.finish().unwrap();
    let times = std::fs::read_to_string(dir.join("times.txt")).unwrap();

    // An extra time stamp.
    std::fs::write(dir.join("times.txt"), format!("{times}3\n")).unwrap();
    let err = KittiSequence::open(&dir).unwrap_err().to_string();
    assert!(err.contains("4 time stamps for 3 scans"), "{err}");
    std::fs::write(dir.join("times.txt"), &times).unwrap();

    // A pose missing.
    let poses = std::fs::read_to_string(dir.join("poses.txt")).unwrap();
    let two: String = poses.lines().take(2).map(|l| format!("{l}\n")).collect();
    std::fs::write(dir.join("poses.txt"), two).unwrap();
    let err = KittiSequence::open(&dir).unwrap_err().to_string();
    assert!(err.contains("2 poses for 3 scans"), "{err}");
    std::fs::write(dir.join("poses.txt"), &poses).unwrap();
    assert_eq!(KittiSequence::open(&dir).unwrap().len(), 3);

    // A gap in the scan numbers.
    std::fs::rename(
        dir.join("velodyne/000001.bin"),
        dir.join("velodyne/000005.bin"),
    )
    .unwrap();
    let err = KittiSequence::open(&dir).unwrap_err().to_string();
    assert!(err.contains("frame 1 missing"), "{err}");
    std::fs::rename(
        dir.join("velodyne/000005.bin"),
        dir.join("velodyne/000001.bin"),
    )
    .unwrap();

    // A duplicate frame number and a non-numeric scan name.
    std::fs::write(dir.join("velodyne/1.bin"), []).unwrap();
    let err = KittiSequence::open(&dir).unwrap_err().to_string();
    assert!(err.contains("frame 1 twice"), "{err}");
    std::fs::remove_file(dir.join("velodyne/1.bin")).unwrap();
    std::fs::write(dir.join("velodyne/scan.bin"), []).unwrap();
    assert!(KittiSequence::open(&dir).is_err());
    std::fs::remove_file(dir.join("velodyne/scan.bin")).unwrap();

    // A leftover of an interrupted scan write is ignored.
    std::fs::write(dir.join("velodyne/000003.bin.partial"), [1, 2, 3]).unwrap();
    assert_eq!(KittiSequence::open(&dir).unwrap().len(), 3);
}

#[test]
fn sequence_survives_a_crash_without_finish() {
    let dir = scratch("sequence_crash");
    let mut w = KittiSequenceWriter::create(&dir, &calib()).unwrap();
    w.push(0.0, &points(3), &pose(0)).unwrap();
    w.push(0.1, &points(5), &pose(1)).unwrap();
    // No finish, no destructor: every line must be on disk already.
    std::mem::forget(w);
    let seq = KittiSequence::open(&dir).unwrap();
    assert_eq!(seq.times, vec![0.0, 0.1]);
    assert_eq!(seq.scan(1).unwrap(), points(5));
    assert_eq!(seq.poses.unwrap().len(), 2);
}

#[test]
fn sequence_rejects_non_finite_frames_before_writing() {
    let dir = scratch("sequence_non_finite");
    let mut w = KittiSequenceWriter::create(&dir, &calib()).unwrap();
    assert!(matches!(
        w.push(f64::NAN, &points(3), &pose(0)),
        Err(IoError::InvalidData(_))
    ));
    let bad = Isometry3::translation(f64::INFINITY, 0.0, 0.0);
    assert!(matches!(
        w.push(0.0, &points(3), &bad),
        Err(IoError::InvalidData(_))
    ));
    assert_eq!(w.frames(), 0);
    w.push(0.0, &points(3), &pose(0)).unwrap();
    w.finish().unwrap();
    let seq = KittiSequence::open(&dir).unwrap();
    assert_eq!(seq.len(), 1);
    assert!(seq.scan_path(0).unwrap().ends_with("velodyne/000000.bin"));
}
