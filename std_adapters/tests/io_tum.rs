//! TUM trajectories: formatting, writer/reader round trip, errors, and the real TUM RGB-D
//! ground-truth files of `shared/data/trajectories/`.

use lidarpose_std::io::{format_tum_line, read_tum, IoError, TumWriter};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

#[path = "../../tests/support/prerequisites.rs"]
mod prerequisites;

const FR1_XYZ: &str = "trajectories/freiburg1_xyz-groundtruth.txt";
const FR2_DESK: &str = "trajectories/fr2_desk_groundtruth.txt";

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("io_tum_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn pose(i: usize) -> Isometry3<f64> {
    let k = i as f64;
    Isometry3::from_parts(
        Translation3::new(0.1 * k, -1e-9 * k, 1e17 + k),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.7 * k, -0.2, 1.0 / (k + 3.0))),
    )
}

#[test]
fn line_format_is_t_translation_quaternion_xyzw() {
    let p = Isometry3::from_parts(
        Translation3::new(1.0, -2.0, 3.25),
        UnitQuaternion::from_quaternion(Quaternion::new(0.5, 0.5, -0.5, 0.5)),
    );
    assert_eq!(
        format_tum_line(1305031098.6659, &p),
        "1305031098.6659 1 -2 3.25 0.5 -0.5 0.5 0.5"
    );
    assert_eq!(
        format_tum_line(0.0, &Isometry3::translation(1e-7, 0.0, 0.0)),
        "0 1e-7 0 0 0 0 0 1"
    );
}

#[test]
fn writer_reader_round_trip_is_bit_exact() {
    let path = scratch("round_trip").join("traj.txt");
    let mut w = TumWriter::create(&path).unwrap();
    let stamps: Vec<f64> = (0..50).map(|i| 1305031098.6659 + 0.01 * i as f64).collect();
    for (i, t) in stamps.iter().enumerate() {
        w.push(*t, &pose(i)).unwrap();
    }
    w.finish().unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(
        text.starts_with("# timestamp tx ty tz qx qy qz qw\n"),
        "{text}"
    );
    let back = read_tum(&path).unwrap();
    assert_eq!(back.len(), 50);
    for (i, (t, p)) in back.iter().enumerate() {
        assert_eq!(t.to_bits(), stamps[i].to_bits());
        assert_eq!(p.translation, pose(i).translation);
        assert_eq!(p.rotation.coords, pose(i).rotation.coords, "pose {i}");
    }
}

#[test]
fn writer_flushes_each_line_and_rejects_non_finite() {
    let path = scratch("flush").join("traj.txt");
    let mut w = TumWriter::create(&path).unwrap();
    w.push(1.0, &pose(1)).unwrap();
    assert!(matches!(
        w.push(f64::NAN, &pose(2)),
        Err(IoError::InvalidData(_))
    ));
    assert!(matches!(
        w.push(2.0, &Isometry3::translation(0.0, f64::NAN, 0.0)),
        Err(IoError::InvalidData(_))
    ));
    w.push(3.0, &pose(3)).unwrap();
    // Read while the writer is still open: both good lines are in the file already.
    let back = read_tum(&path).unwrap();
    assert_eq!(back.iter().map(|(t, _)| *t).collect::<Vec<_>>(), [1.0, 3.0]);
    w.finish().unwrap();
}

#[test]
fn comments_and_blank_lines_are_skipped_and_quaternions_normalized() {
    let path = scratch("comments").join("traj.txt");
    std::fs::write(
        &path,
        "# header\n\n  # indented comment\n1.5 1 2 3 0 0 0 2\r\n2.5 0 0 0 0 0 2 2\n",
    )
    .unwrap();
    let back = read_tum(&path).unwrap();
    assert_eq!(back.len(), 2);
    assert_eq!(back[0].0, 1.5);
    assert_eq!(back[0].1.translation.vector, Vector3::new(1.0, 2.0, 3.0));
    assert_eq!(back[0].1.rotation, UnitQuaternion::identity());
    let q = back[1].1.rotation;
    assert!((q.norm() - 1.0).abs() < 1e-15);
    assert!((q.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
}

#[test]
fn malformed_lines_are_rejected_with_line_numbers() {
    let path = scratch("malformed").join("traj.txt");
    let good = format_tum_line(1.0, &pose(1));
    let cases = [
        ("1 2 3 4 5 6 7", "expected 8 numbers, found 7"),
        ("1 2 3 4 5 6 7 8 9", "expected 8 numbers, found 9"),
        ("1 2 3 4 0 0 0 0", "zero quaternion"),
        ("1 2 3 4 0 0 nan 1", "not finite"),
        ("1 2 3 4 0 0 inf 1", "not finite"),
        ("1 2 3 4 0 0 0 one", "`one` is not a number"),
    ];
    for (bad, why) in cases {
        std::fs::write(&path, format!("# c\n{good}\n{bad}\n{good}\n")).unwrap();
        match read_tum(&path) {
            Err(IoError::Malformed { line, msg, .. }) => {
                assert_eq!(line, 3, "{bad}");
                assert!(msg.contains(why), "{bad}: {msg}");
            }
            other => panic!("{bad}: expected Malformed, got {other:?}"),
        }
    }
}

/// Checks a real ground-truth file: count, first and last stamps, the first pose, and that
/// stamps never decrease, with `repeats` stamps equal to the one before.
fn check_real(path: &Path, count: usize, first: [f64; 8], last_t: f64, repeats: usize) {
    let traj = read_tum(path).unwrap();
    assert_eq!(traj.len(), count);
    let (t0, p0) = &traj[0];
    assert_eq!(*t0, first[0]);
    assert_eq!(
        p0.translation.vector,
        Vector3::new(first[1], first[2], first[3])
    );
    let q = Quaternion::new(first[7], first[4], first[5], first[6]).normalize();
    assert!((p0.rotation.coords - q.coords).norm() < 1e-15);
    assert_eq!(traj[count - 1].0, last_t);
    for w in traj.windows(2) {
        assert!(
            w[1].0 >= w[0].0,
            "stamps decrease: {} then {}",
            w[0].0,
            w[1].0
        );
    }
    let equal = traj.windows(2).filter(|w| w[1].0 == w[0].0).count();
    assert_eq!(equal, repeats);
    for (_, p) in &traj {
        assert!((p.rotation.norm() - 1.0).abs() < 1e-15);
    }
}

#[test]
fn real_tum_fr1_xyz_groundtruth() {
    let Some(path) = prerequisites::fixture(FR1_XYZ) else {
        return;
    };
    let first = [
        1305031098.6659,
        1.3563,
        0.6305,
        1.6380,
        0.6132,
        0.5962,
        -0.3311,
        -0.3986,
    ];
    check_real(&path, 3000, first, 1305031128.7555, 0);
}

#[test]
fn real_tum_fr2_desk_groundtruth() {
    let Some(path) = prerequisites::fixture(FR2_DESK) else {
        return;
    };
    let first = [
        1311868163.8697,
        -0.1357,
        -1.4217,
        1.4764,
        0.6453,
        -0.5498,
        0.3363,
        -0.4101,
    ];
    // The file itself repeats one stamp (1311868229.5760, lines 10862 and 10863).
    check_real(&path, 20957, first, 1311868263.2342, 1);
}

#[test]
fn real_file_rewritten_reads_back_identically() {
    let Some(path) = prerequisites::fixture(FR1_XYZ) else {
        return;
    };
    let traj = read_tum(&path).unwrap();
    let out = scratch("rewrite").join("fr1.txt");
    let mut w = TumWriter::create(&out).unwrap();
    for (t, p) in &traj {
        w.push(*t, p).unwrap();
    }
    w.finish().unwrap();
    let back = read_tum(&out).unwrap();
    assert_eq!(back, traj);
}
