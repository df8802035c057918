//! `McapReader`: real fixtures (ROS 2 HDL-32E scans, ROS 1 files, odd and broken files),
//! round trips through our writers, synthetic `PointCloud2` layouts, and damaged files.

mod common;
use common::{points, pose};

use lidarpose_std::io::cloud::Cloud;
use lidarpose_std::io::mcap_in::{ItemKind, McapItem, McapReader, McapReaderOptions, McapSummary};
use lidarpose_std::io::ros2::{
    PointCloud2Msg, PointField, PoseStampedMsg, POINTCLOUD2_SCHEMA, POINTCLOUD2_TYPE,
    POSE_STAMPED_SCHEMA, POSE_STAMPED_TYPE,
};
use lidarpose_std::io::{IoError, SequenceMcapWriter};
use lidarpose_std::replay::Recorder;
use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions};
use nalgebra::Isometry3;
use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

#[path = "../../tests/support/prerequisites.rs"]
mod prerequisites;

/// The folders of shared/data that the real fixtures come from.
const MCAP_DATA: &str = "mcap";
const SCAN_DATA: &str = "scans";

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("mcap_in_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The path of fixture `name` in the shared/data folder `dir`, or `None` when it is missing
/// and `LIDARPOSE_REQUIRE_FIXTURES` is not set (`prerequisites::fixture`).
fn fixture(dir: &str, name: &str) -> Option<PathBuf> {
    prerequisites::fixture(&format!("{dir}/{name}"))
}

/// Everything a reader yields: the items, every error (with the number of items before it),
/// and the summary at the end.
struct ReadBack {
    items: Vec<McapItem>,
    errors: Vec<(usize, IoError)>,
    summary: McapSummary,
}

fn read_with(path: &Path, options: McapReaderOptions) -> ReadBack {
    let mut reader = McapReader::open_with(path, options).unwrap();
    let mut back = ReadBack {
        items: Vec::new(),
        errors: Vec::new(),
        summary: McapSummary::default(),
    };
    for item in reader.by_ref() {
        match item {
            Ok(item) => back.items.push(item),
            Err(e) => back.errors.push((back.items.len(), e)),
        }
    }
    assert!(reader.next().is_none(), "the iterator is fused");
    back.summary = reader.summary().clone();
    back
}

fn read(path: &Path) -> ReadBack {
    read_with(path, McapReaderOptions::new())
}

/// Reads a file that must be whole and valid: no error, end magic reached.
fn read_ok(path: &Path) -> (Vec<McapItem>, McapSummary) {
    let back = read(path);
    assert!(
        back.errors.is_empty(),
        "{}: {:?}",
        path.display(),
        back.errors
    );
    assert!(back.summary.complete);
    (back.items, back.summary)
}

fn cloud_of(item: &McapItem) -> (&str, u64, u64, &str, &Cloud) {
    match item {
        McapItem::Cloud {
            topic,
            log_time_ns,
            stamp_ns,
            frame_id,
            cloud,
            origin,
        } => {
            assert_eq!(*origin, None);
            (topic, *log_time_ns, *stamp_ns, frame_id, cloud)
        }
        other => panic!("expected a cloud, got {other:?}"),
    }
}

/// Points compared bit for bit (NaN equal to NaN of the same payload).
fn same_bits(a: &[[f32; 4]], b: &[[f32; 4]]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(p, q)| p.iter().zip(q).all(|(x, y)| x.to_bits() == y.to_bits()))
}

/// The `POINTS` count in the header of a PCD file.
fn pcd_points(path: &Path) -> usize {
    let bytes = std::fs::read(path).unwrap();
    let header_end = bytes
        .windows(5)
        .position(|w| w == b"DATA ")
        .expect("a PCD header");
    let header = std::str::from_utf8(&bytes[..header_end]).unwrap();
    header
        .lines()
        .find_map(|l| l.strip_prefix("POINTS "))
        .expect("a POINTS line")
        .trim()
        .parse()
        .unwrap()
}

// ---------------------------------------------------------------- real fixtures

#[test]
fn hdl32_zstd_and_uncompressed_give_the_same_real_scans() {
    let (Some(zstd), Some(plain)) = (
        fixture(MCAP_DATA, "hdl32_two_scans_zstd.mcap"),
        fixture(MCAP_DATA, "hdl32_two_scans_uncompressed.mcap"),
    ) else {
        return;
    };
    let pcds: Vec<Option<PathBuf>> = ["251370668.pcd", "251371071.pcd"]
        .iter()
        .map(|p| fixture(SCAN_DATA, p))
        .collect();
    let (zstd_items, zstd_summary) = read_ok(&zstd);
    let (plain_items, plain_summary) = read_ok(&plain);
    assert_eq!(zstd_items, plain_items, "same clouds from both files");
    assert_eq!(zstd_summary.topics, plain_summary.topics);
    assert_eq!(zstd_summary.profile, "ros2");
    assert!(zstd_summary.chunks >= 1 && plain_summary.chunks >= 1);
    assert_eq!(zstd_summary.items(ItemKind::Cloud), 2);
    assert_eq!(zstd_summary.items(ItemKind::Pose), 0);
    let t = &zstd_summary.topics["/velodyne_points"];
    assert_eq!(
        (
            t.schema.as_str(),
            t.kind,
            t.messages,
            t.items,
            t.skipped,
            t.failed
        ),
        (POINTCLOUD2_TYPE, Some(ItemKind::Cloud), 2, 2, 0, 0)
    );

    assert_eq!(zstd_items.len(), 2);
    for ((item, (stamp, count)), pcd) in zstd_items
        .iter()
        .zip([(1_000_000_000, 69_088), (1_100_000_000, 69_792)])
        .zip(&pcds)
    {
        let (topic, _log_time, stamp_ns, frame_id, cloud) = cloud_of(item);
        assert_eq!(
            (topic, stamp_ns, frame_id),
            ("/velodyne_points", stamp, "velodyne")
        );
        assert_eq!(cloud.len(), count);
        assert_eq!((cloud.width, cloud.height), (count as u32, 1));
        assert!(cloud.has_intensity);
        assert!(cloud.points.iter().all(|p| p.iter().all(|v| v.is_finite())));
        let max_range = cloud
            .points
            .iter()
            .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
            .fold(0.0f32, f32::max);
        assert!(max_range > 10.0 && max_range < 200.0, "{max_range}");
        if let Some(pcd) = pcd {
            assert_eq!(pcd_points(pcd), count, "{}", pcd.display());
        }
    }
}

#[test]
fn ros1_profile_files_are_read_to_the_end_and_skipped() {
    let (Some(zstd), Some(plain)) = (
        fixture(MCAP_DATA, "compressed.mcap"),
        fixture(MCAP_DATA, "uncompressed.mcap"),
    ) else {
        return;
    };
    let (zstd_items, zstd_summary) = read_ok(&zstd);
    let (plain_items, plain_summary) = read_ok(&plain);
    assert!(zstd_items.is_empty() && plain_items.is_empty());
    assert_eq!(zstd_summary.profile, "ros1");
    assert_eq!(zstd_summary.topics, plain_summary.topics);
    assert_eq!(zstd_summary.chunks, plain_summary.chunks);
    assert!(zstd_summary.chunks > 1);
    let topics: Vec<_> = zstd_summary.topics.keys().map(String::as_str).collect();
    assert_eq!(topics, ["/diagnostics", "/tf"]);
    for t in zstd_summary.topics.values() {
        assert_eq!(t.message_encoding, "ros1");
        assert_eq!(t.kind, None);
        assert!(t.messages > 0);
        assert_eq!((t.skipped, t.items, t.failed), (t.messages, 0, 0));
    }
    assert_eq!(zstd_summary.skipped(), zstd_summary.messages());
}

#[test]
fn file_with_no_summary_section_is_read_fully() {
    let Some(path) = fixture(MCAP_DATA, "zstd_chunk_with_padding.mcap") else {
        return;
    };
    let (items, summary) = read_ok(&path);
    assert!(items.is_empty());
    assert_eq!(summary.chunks, 1);
    // Its 12 messages are on channel 0, which it never defines: skipped, counted.
    assert_eq!(summary.unknown_channel, 12);
    assert_eq!((summary.messages(), summary.skipped()), (12, 12));
    assert!(summary.topics.is_empty());
}

#[test]
fn chunk_never_closed_is_a_corrupt_error_at_its_offset() {
    let Some(path) = fixture(MCAP_DATA, "chunk_not_closed.mcap") else {
        return;
    };
    let back = read(&path);
    assert!(back.items.is_empty());
    assert!(!back.summary.complete);
    assert_eq!(back.errors.len(), 1);
    match &back.errors[0].1 {
        IoError::Corrupt { offset, msg, .. } => {
            // Magic (8) + header record (9 + 22): the chunk record starts at byte 39.
            assert_eq!(*offset, 39);
            assert!(msg.contains("runs past the end of the file"), "{msg}");
        }
        e => panic!("expected Corrupt, got {e:?}"),
    }
}

#[test]
fn not_an_mcap_file_fails_to_open() {
    let dir = scratch("not_mcap");
    for (name, bytes) in [
        ("empty", &b""[..]),
        ("text", &b"hello, this is not an MCAP file at all"[..]),
        ("magic_only", &b"\x89MCAP0\r\n"[..]),
    ] {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        match McapReader::open(&path) {
            Err(IoError::Corrupt { offset, .. }) => assert!(offset <= 8, "{name}"),
            Err(e) => panic!("{name}: {e}"),
            Ok(_) => panic!("{name}: opened"),
        }
    }
    assert!(matches!(
        McapReader::open(&dir.join("missing.mcap")),
        Err(IoError::Io { .. })
    ));
}

// ---------------------------------------------------------------- our writers

/// Writes the sequence of [`sequence_items`] with `SequenceMcapWriter`.
fn write_sequence(path: &Path, finish: bool) -> Vec<McapItem> {
    let mut w = SequenceMcapWriter::create(path).unwrap();
    let mut expected = Vec::new();
    for i in 0..4 {
        let t = 1_000_000_000 + 100_000_000 * i as u64;
        let mut pts = points(20 + 7 * i, i as f32);
        pts[3] = [f32::NAN, 1.0, 2.0, 0.5];
        pts[5] = [f32::NAN; 4];
        w.write_cloud("/lidar/points", t, "lidar", &pts).unwrap();
        w.write_pose("/lidar/pose", t, "world", &pose(i)).unwrap();
        w.write_transform("/tf", t, "world", "lidar", &pose(i + 10))
            .unwrap();
        expected.push(McapItem::Cloud {
            topic: "/lidar/points".into(),
            log_time_ns: t,
            stamp_ns: t,
            frame_id: "lidar".into(),
            cloud: Cloud::unorganized(pts, true),
            origin: None,
        });
        expected.push(McapItem::Pose {
            topic: "/lidar/pose".into(),
            log_time_ns: t,
            stamp_ns: t,
            parent_frame: "world".into(),
            child_frame: None,
            pose: pose(i),
        });
        expected.push(McapItem::Pose {
            topic: "/tf".into(),
            log_time_ns: t,
            stamp_ns: t,
            parent_frame: "world".into(),
            child_frame: Some("lidar".into()),
            pose: pose(i + 10),
        });
    }
    if finish {
        w.finish().unwrap();
    } else {
        // As after a crash: no summary, no footer, no destructor.
        std::mem::forget(w);
    }
    expected
}

/// `got == want`, with cloud points compared bit for bit (NaN payloads included).
fn assert_items_eq(got: &[McapItem], want: &[McapItem]) {
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(want) {
        match (g, w) {
            (McapItem::Cloud { cloud: cg, .. }, McapItem::Cloud { cloud: cw, .. }) => {
                assert!(same_bits(&cg.points, &cw.points));
                assert_eq!(
                    (cg.has_intensity, cg.width, cg.height),
                    (cw.has_intensity, cw.width, cw.height)
                );
                let strip = |i: &McapItem| match i {
                    McapItem::Cloud {
                        topic,
                        log_time_ns,
                        stamp_ns,
                        frame_id,
                        origin,
                        ..
                    } => (
                        topic.clone(),
                        *log_time_ns,
                        *stamp_ns,
                        frame_id.clone(),
                        *origin,
                    ),
                    _ => unreachable!(),
                };
                assert_eq!(strip(g), strip(w));
            }
            _ => assert_eq!(g, w),
        }
    }
}

#[test]
fn sequence_writer_round_trip_is_exact() {
    let path = scratch("sequence").join("seq.mcap");
    let expected = write_sequence(&path, true);
    let (items, summary) = read_ok(&path);
    assert_items_eq(&items, &expected);
    if let McapItem::Pose { pose: p, .. } = &items[1] {
        assert_eq!(p.rotation.coords, pose(0).rotation.coords, "bit exact");
    }
    assert_eq!(summary.profile, "ros2");
    assert_eq!(summary.items(ItemKind::Cloud), 4);
    assert_eq!(summary.items(ItemKind::Pose), 8);
    assert_eq!((summary.messages(), summary.skipped()), (12, 0));
    assert_eq!(
        summary.chunks, 12,
        "our writer closes a chunk after every message"
    );
}

#[test]
fn topic_option_keeps_only_the_given_topics() {
    let path = scratch("topics").join("seq.mcap");
    let expected = write_sequence(&path, true);
    let back = read_with(&path, McapReaderOptions::new().topics(["/tf", "/nowhere"]));
    assert!(back.errors.is_empty());
    let want: Vec<_> = expected
        .into_iter()
        .filter(|i| i.topic() == "/tf")
        .collect();
    assert_eq!(back.items, want);
    let t = &back.summary.topics;
    assert!(t["/tf"].selected && !t["/lidar/points"].selected);
    assert_eq!((t["/tf"].items, t["/tf"].skipped), (4, 0));
    assert_eq!(
        (t["/lidar/points"].messages, t["/lidar/points"].skipped),
        (4, 4)
    );
    assert!(!t.contains_key("/nowhere"));
}

#[test]
fn crashed_writer_file_gives_every_message_then_one_error() {
    let path = scratch("crash").join("seq.mcap");
    let expected = write_sequence(&path, false);
    let len = std::fs::metadata(&path).unwrap().len();
    let back = read(&path);
    assert_items_eq(&back.items, &expected);
    assert_eq!(back.errors.len(), 1);
    assert_eq!(back.errors[0].0, expected.len());
    match &back.errors[0].1 {
        IoError::Corrupt { offset, msg, .. } => {
            assert_eq!(*offset, len);
            assert!(msg.contains("no footer"), "{msg}");
        }
        e => panic!("expected Corrupt, got {e:?}"),
    }
    assert!(!back.summary.complete);
}

#[test]
fn recorder_round_trip_is_exact() {
    let dir = scratch("recorder");
    let mcap_path = dir.join("run.mcap");
    let mut rec = Recorder::create(&dir.join("run.tum"), &mcap_path, true).unwrap();
    let frames = 12;
    let t = |i: usize| 5_000_000_000 + 100_000_000 * i as u64;
    let xyz = |i: usize| -> Vec<[f32; 3]> {
        points(10 + i, i as f32)
            .iter()
            .map(|p| [p[0], p[1], if i == 3 { f32::NAN } else { p[2] }])
            .collect()
    };
    for i in 0..frames {
        let truth = pose(i + 100);
        rec.record(t(i), t(i) as f64 * 1e-9, &pose(i), Some(&truth), &xyz(i))
            .unwrap();
    }
    rec.finish().unwrap();

    let (items, summary) = read_ok(&mcap_path);
    assert_eq!(summary.profile, "");
    let mut expected = Vec::new();
    for i in 0..frames {
        let pose_item = |topic: &str, child: Option<&str>, p| McapItem::Pose {
            topic: topic.into(),
            log_time_ns: t(i),
            stamp_ns: t(i),
            parent_frame: "world".into(),
            child_frame: child.map(Into::into),
            pose: p,
        };
        expected.push(pose_item("/estimate/pose", None, pose(i)));
        expected.push(pose_item("/tf", Some("lidar"), pose(i)));
        expected.push(pose_item("/ground_truth/pose", None, pose(i + 100)));
        let pts = xyz(i).iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        expected.push(McapItem::Cloud {
            topic: "/lidar/points".into(),
            log_time_ns: t(i),
            stamp_ns: t(i),
            frame_id: "lidar".into(),
            cloud: Cloud::unorganized(pts, false),
            origin: None,
        });
    }
    assert_items_eq(&items, &expected);
    // The paths (foxglove.PosesInFrame) are not decoded: counted as skipped.
    let path_topic = &summary.topics["/estimate/path"];
    assert_eq!(path_topic.schema, "foxglove.PosesInFrame");
    assert_eq!(path_topic.kind, None);
    assert_eq!((path_topic.messages, path_topic.skipped), (2, 2));
    assert_eq!(summary.topics["/ground_truth/path"].skipped, 2);
    assert_eq!(summary.items(ItemKind::Pose), 3 * frames as u64);
    assert_eq!(summary.items(ItemKind::Cloud), frames as u64);
}

// ---------------------------------------------------------------- synthetic layouts

fn field(name: &str, offset: u32, datatype: u8) -> PointField {
    PointField {
        name: name.into(),
        offset,
        datatype,
        count: 1,
    }
}

/// A `PointCloud2` of `h` × `w` points laid out by `fields` (name, offset, datatype): the
/// `x y z intensity` of point `k` come from `value(k)`, other fields are filled with `0xAB`,
/// rows are padded to `row_step`.
#[allow(clippy::too_many_arguments)]
fn synthetic(
    h: u32,
    w: u32,
    point_step: u32,
    row_step: u32,
    fields: Vec<PointField>,
    big_endian: bool,
    value: impl Fn(usize) -> [f64; 4],
) -> PointCloud2Msg {
    let mut data = vec![0xABu8; (h * row_step) as usize];
    for r in 0..h as usize {
        for c in 0..w as usize {
            let k = r * w as usize + c;
            let v = value(k);
            let at = r * row_step as usize + c * point_step as usize;
            for f in &fields {
                let Some(i) = ["x", "y", "z", "intensity"]
                    .iter()
                    .position(|n| *n == f.name)
                else {
                    continue;
                };
                let x = v[i];
                let bytes: Vec<u8> = match (f.datatype, big_endian) {
                    (PointField::FLOAT32, false) => (x as f32).to_le_bytes().to_vec(),
                    (PointField::FLOAT32, true) => (x as f32).to_be_bytes().to_vec(),
                    (PointField::FLOAT64, false) => x.to_le_bytes().to_vec(),
                    (PointField::FLOAT64, true) => x.to_be_bytes().to_vec(),
                    (PointField::UINT16, false) => (x as u16).to_le_bytes().to_vec(),
                    (PointField::UINT16, true) => (x as u16).to_be_bytes().to_vec(),
                    (PointField::INT8, _) => vec![x as i8 as u8],
                    (PointField::UINT8, _) => vec![x as u8],
                    (PointField::INT32, false) => (x as i32).to_le_bytes().to_vec(),
                    (PointField::UINT32, true) => (x as u32).to_be_bytes().to_vec(),
                    (d, _) => panic!("datatype {d} not used here"),
                };
                let o = at + f.offset as usize;
                data[o..o + bytes.len()].copy_from_slice(&bytes);
            }
        }
    }
    PointCloud2Msg {
        stamp_ns: 42_000_000_007,
        frame_id: "os_sensor".into(),
        height: h,
        width: w,
        fields,
        is_bigendian: big_endian,
        point_step,
        row_step,
        data,
        is_dense: false,
    }
}

/// The layouts of the synthetic tests, each with the points it must give.
fn layouts() -> Vec<(&'static str, PointCloud2Msg, Cloud)> {
    use PointField as F;
    let value = |k: usize| {
        let k = k as f64;
        [k * 0.5 - 3.0, 1e3 + k, -k * 1e-3, (k * 7.0) % 251.0]
    };
    let expect = |n: usize, w: u32, h: u32, intensity: bool, nan: &[usize]| {
        let points = (0..n)
            .map(|k| {
                let v = value(k);
                if nan.contains(&k) {
                    [
                        f32::NAN,
                        f32::NAN,
                        f32::NAN,
                        if intensity { v[3] as f32 } else { 0.0 },
                    ]
                } else {
                    [
                        v[0] as f32,
                        v[1] as f32,
                        v[2] as f32,
                        if intensity { v[3] as f32 } else { 0.0 },
                    ]
                }
            })
            .collect();
        Cloud {
            points,
            has_intensity: intensity,
            width: w,
            height: h,
        }
    };
    let with_nan = |nan: &'static [usize]| {
        move |k: usize| {
            let v = value(k);
            if nan.contains(&k) {
                [f64::NAN, f64::NAN, f64::NAN, v[3]]
            } else {
                v
            }
        }
    };
    vec![
        (
            "float64 xyz, float32 intensity",
            synthetic(
                1,
                9,
                32,
                9 * 32,
                vec![
                    field("x", 0, F::FLOAT64),
                    field("y", 8, F::FLOAT64),
                    field("z", 16, F::FLOAT64),
                    field("intensity", 24, F::FLOAT32),
                ],
                false,
                value,
            ),
            expect(9, 9, 1, true, &[]),
        ),
        (
            "big-endian float32, uint16 intensity",
            synthetic(
                1,
                6,
                14,
                6 * 14,
                vec![
                    field("x", 0, F::FLOAT32),
                    field("y", 4, F::FLOAT32),
                    field("z", 8, F::FLOAT32),
                    field("intensity", 12, F::UINT16),
                ],
                true,
                value,
            ),
            expect(6, 6, 1, true, &[]),
        ),
        (
            "extra fields and padding, fields out of order",
            synthetic(
                1,
                5,
                48,
                5 * 48,
                vec![
                    field("ring", 0, F::UINT16),
                    field("t", 2, F::UINT32),
                    field("z", 8, F::FLOAT32),
                    field("time", 16, F::FLOAT64),
                    field("x", 24, F::FLOAT32),
                    field("rgb", 28, 0), // not a datatype: ignored, never read
                    field("y", 36, F::FLOAT32),
                    field("intensity", 40, F::UINT8),
                ],
                false,
                value,
            ),
            expect(5, 5, 1, true, &[]),
        ),
        (
            "organized 4 × 3 with NaNs and padded rows, no intensity",
            synthetic(
                3,
                4,
                16,
                4 * 16 + 12,
                vec![
                    field("x", 0, F::FLOAT32),
                    field("y", 4, F::FLOAT32),
                    field("z", 8, F::FLOAT32),
                ],
                false,
                with_nan(&[1, 6, 11]),
            ),
            expect(12, 4, 3, false, &[1, 6, 11]),
        ),
        (
            "int8 intensity",
            synthetic(
                1,
                4,
                13,
                4 * 13,
                vec![
                    field("intensity", 0, F::INT8),
                    field("x", 1, F::FLOAT32),
                    field("y", 5, F::FLOAT32),
                    field("z", 9, F::FLOAT32),
                ],
                false,
                |k| {
                    let v = value(k);
                    [v[0], v[1], v[2], k as f64 * 9.0 - 20.0]
                },
            ),
            Cloud {
                points: (0..4)
                    .map(|k| {
                        let v = value(k);
                        [v[0] as f32, v[1] as f32, v[2] as f32, k as f32 * 9.0 - 20.0]
                    })
                    .collect(),
                has_intensity: true,
                width: 4,
                height: 1,
            },
        ),
        (
            "big-endian float64 with uint32 intensity",
            synthetic(
                2,
                3,
                28,
                3 * 28,
                vec![
                    field("x", 0, F::FLOAT64),
                    field("y", 8, F::FLOAT64),
                    field("z", 16, F::FLOAT64),
                    field("intensity", 24, F::UINT32),
                ],
                true,
                with_nan(&[4]),
            ),
            expect(6, 3, 2, true, &[4]),
        ),
    ]
}

fn assert_cloud_eq(name: &str, got: &Cloud, want: &Cloud) {
    assert!(
        same_bits(&got.points, &want.points),
        "{name}: {:?} != {:?}",
        got.points,
        want.points
    );
    assert_eq!(
        (got.has_intensity, got.width, got.height),
        (want.has_intensity, want.width, want.height),
        "{name}"
    );
}

#[test]
fn point_cloud2_layouts_decode_to_the_right_points() {
    for (name, msg, want) in layouts() {
        let bytes = msg.encode().unwrap();
        let back = PointCloud2Msg::decode(&bytes).unwrap();
        assert_eq!(back, msg, "{name}");
        assert_cloud_eq(name, &back.to_cloud().unwrap(), &want);
        if want.has_intensity {
            assert!(same_bits(&back.to_xyzi().unwrap(), &want.points), "{name}");
        } else {
            assert!(back.to_xyzi().is_err(), "{name}: to_xyzi needs intensity");
        }
    }
}

#[test]
fn point_cloud2_layout_errors_are_invalid_data() {
    let (_, good, _) = layouts().swap_remove(0);
    let check = |msg: &PointCloud2Msg, needle: &str| match msg.to_cloud() {
        Err(IoError::InvalidData(m)) => assert!(m.contains(needle), "{m}"),
        other => panic!("expected InvalidData with {needle:?}, got {other:?}"),
    };
    let mut m = good.clone();
    m.fields[3].datatype = 0;
    check(&m, "datatype 0");
    let mut m = good.clone();
    m.fields[3].offset = 30;
    check(&m, "offset 30");
    let mut m = good.clone();
    m.fields[0].datatype = PointField::UINT16;
    check(&m, "datatype 4");
    let mut m = good.clone();
    m.data.pop();
    check(&m, "bytes");
    let mut m = good.clone();
    m.row_step -= 1;
    check(&m, "row_step");
    // Empty clouds (even 2^32 - 1 empty rows) are fine and fast.
    let mut m = good.clone();
    (m.width, m.row_step, m.data) = (0, 0, Vec::new());
    m.height = u32::MAX;
    let c = m.to_cloud().unwrap();
    assert!(c.is_empty());
    assert_eq!((c.width, c.height), (0, u32::MAX));
}

/// Writes `messages` (topic, schema name, log time, CDR bytes) into a ROS 2 MCAP file with
/// the mcap crate's writer.
fn write_raw(path: &Path, options: WriteOptions, messages: &[(&str, &str, u64, Vec<u8>)]) {
    let file = BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = options.profile("ros2").create(file).unwrap();
    let mut channels = BTreeMap::new();
    for (seq, (topic, schema, t, data)) in messages.iter().enumerate() {
        let id = *channels.entry(*topic).or_insert_with(|| {
            let text = match *schema {
                POINTCLOUD2_TYPE => POINTCLOUD2_SCHEMA,
                POSE_STAMPED_TYPE => POSE_STAMPED_SCHEMA,
                _ => "",
            };
            let s = w.add_schema(schema, "ros2msg", text.as_bytes()).unwrap();
            w.add_channel(s, topic, "cdr", &BTreeMap::new()).unwrap()
        });
        let header = MessageHeader {
            channel_id: id,
            sequence: seq as u32,
            log_time: *t,
            publish_time: *t,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
}

fn layout_messages() -> Vec<(&'static str, &'static str, u64, Vec<u8>)> {
    layouts()
        .into_iter()
        .enumerate()
        .map(|(i, (_, msg, _))| {
            (
                "/points",
                POINTCLOUD2_TYPE,
                100 + i as u64,
                msg.encode().unwrap(),
            )
        })
        .collect()
}

#[test]
fn synthetic_layouts_through_mcap_with_every_compression() {
    let dir = scratch("layouts");
    let want: Vec<_> = layouts();
    let variants = [
        (
            "zstd",
            WriteOptions::new().compression(Some(Compression::Zstd)),
        ),
        (
            "lz4",
            WriteOptions::new().compression(Some(Compression::Lz4)),
        ),
        ("none", WriteOptions::new().compression(None)),
        ("unchunked", WriteOptions::new().use_chunks(false)),
        (
            "no_crc_tiny_chunks",
            WriteOptions::new()
                .compression(Some(Compression::Lz4))
                .chunk_size(Some(64))
                .calculate_chunk_crcs(false),
        ),
    ];
    for (name, options) in variants {
        let path = dir.join(format!("{name}.mcap"));
        write_raw(&path, options, &layout_messages());
        let (items, summary) = read_ok(&path);
        assert_eq!(items.len(), want.len(), "{name}");
        for (i, (item, (layout, msg, cloud))) in items.iter().zip(&want).enumerate() {
            let (topic, log_time, stamp, frame, got) = cloud_of(item);
            assert_eq!(
                (topic, log_time, stamp, frame),
                ("/points", 100 + i as u64, msg.stamp_ns, "os_sensor")
            );
            assert_cloud_eq(layout, got, cloud);
        }
        assert_eq!(summary.items(ItemKind::Cloud), want.len() as u64, "{name}");
        assert_eq!(summary.chunks == 0, name == "unchunked", "{name}");
    }
}

#[test]
fn a_bad_message_is_an_error_and_reading_goes_on() {
    let path = scratch("bad_message").join("bad.mcap");
    let good_cloud = PointCloud2Msg::from_xyzi(7, "lidar", &points(5, 1.0))
        .unwrap()
        .encode()
        .unwrap();
    let mut bad_cloud = good_cloud.clone();
    bad_cloud.truncate(bad_cloud.len() - 9);
    let mut no_x = PointCloud2Msg::from_xyzi(8, "lidar", &points(5, 1.0)).unwrap();
    no_x.fields[0].name = "q".into();
    let good_pose = PoseStampedMsg {
        stamp_ns: 9,
        frame_id: "map".into(),
        pose: pose(3),
    }
    .encode()
    .unwrap();
    write_raw(
        &path,
        WriteOptions::new(),
        &[
            ("/points", POINTCLOUD2_TYPE, 1_000, good_cloud),
            ("/points", POINTCLOUD2_TYPE, 2_000, bad_cloud),
            ("/points", POINTCLOUD2_TYPE, 2_500, no_x.encode().unwrap()),
            ("/pose", POSE_STAMPED_TYPE, 3_000, good_pose.clone()),
            ("/pose", POSE_STAMPED_TYPE, 4_000, good_pose[..20].to_vec()),
            ("/pose", POSE_STAMPED_TYPE, 5_000, good_pose),
        ],
    );
    let back = read(&path);
    assert!(back.summary.complete, "the container is intact");
    assert_eq!(back.items.len(), 3);
    let positions: Vec<_> = back.errors.iter().map(|(n, _)| *n).collect();
    assert_eq!(positions, [1, 1, 2]);
    for ((_, e), (topic, t)) in
        back.errors
            .iter()
            .zip([("/points", 2_000), ("/points", 2_500), ("/pose", 4_000)])
    {
        match e {
            IoError::InvalidData(m) => {
                assert!(
                    m.contains(topic) && m.contains(&format!("log time {t} ns")),
                    "{m}"
                );
                assert!(m.contains("bad.mcap"), "{m}");
            }
            e => panic!("expected InvalidData, got {e:?}"),
        }
    }
    assert!(back.errors[1].1.to_string().contains("no field `x`"));
    let t = &back.summary.topics;
    assert_eq!((t["/points"].items, t["/points"].failed), (1, 2));
    assert_eq!((t["/pose"].items, t["/pose"].failed), (2, 1));
    assert_eq!(back.summary.failed(), 3);
}

// ---------------------------------------------------------------- damaged files

/// Reads `bytes` (written to `path`) and checks the damage rules: Ok items, then at most one
/// error that ends the iteration, unless it is a per-message `InvalidData`; never a panic.
/// Returns the items and the terminal error, if any.
fn read_damaged(path: &Path, bytes: &[u8]) -> (Vec<McapItem>, Option<IoError>) {
    std::fs::write(path, bytes).unwrap();
    let mut reader = match McapReader::open(path) {
        Ok(r) => r,
        Err(e) => return (Vec::new(), Some(e)),
    };
    let mut items = Vec::new();
    let mut terminal = None;
    for item in reader.by_ref() {
        assert!(terminal.is_none(), "an item after a terminal error");
        match item {
            Ok(item) => items.push(item),
            Err(IoError::InvalidData(_)) => {}
            Err(e) => terminal = Some(e),
        }
    }
    (items, terminal)
}

/// Cuts `full` at every `step`-th offset: the items before the cut are a prefix of the whole
/// file's, followed by one `Corrupt` error with an offset not past the cut.
fn check_truncations(name: &str, full: &[u8], step: usize) {
    let dir = scratch(&format!("cut_{name}"));
    let path = dir.join("cut.mcap");
    let (all, err) = read_damaged(&path, full);
    assert!(err.is_none(), "{name}: the whole file reads");
    let mut cuts: Vec<usize> = (0..full.len()).step_by(step).collect();
    cuts.extend(full.len().saturating_sub(40)..full.len());
    for cut in cuts {
        let (items, err) = read_damaged(&path, &full[..cut]);
        assert!(items.len() <= all.len(), "{name} cut at {cut}");
        assert_items_eq(&items, &all[..items.len()]);
        match err {
            Some(IoError::Corrupt { offset, .. }) => {
                assert!(offset <= cut as u64, "{name} cut at {cut}: offset {offset}")
            }
            other => panic!("{name} cut at {cut}: expected Corrupt, got {other:?}"),
        }
    }
}

#[test]
fn truncated_files_give_a_prefix_then_one_corrupt_error() {
    let dir = scratch("truncate_src");
    let seq = dir.join("seq.mcap");
    write_sequence(&seq, true);
    check_truncations("sequence", &std::fs::read(&seq).unwrap(), 1);
    let raw = dir.join("raw.mcap");
    write_raw(
        &raw,
        WriteOptions::new().compression(None).chunk_size(Some(200)),
        &layout_messages(),
    );
    check_truncations("uncompressed", &std::fs::read(&raw).unwrap(), 1);
    if let Some(real) = fixture(MCAP_DATA, "hdl32_two_scans_zstd.mcap") {
        let bytes = std::fs::read(real).unwrap();
        check_truncations("hdl32", &bytes, bytes.len() / 23);
    }
}

#[test]
fn every_prefix_of_a_whole_message_set_is_delivered() {
    // The crash-safe writer closes a chunk after each message: a file cut anywhere gives back
    // every message whose chunk is whole.
    let dir = scratch("prefix");
    let path = dir.join("seq.mcap");
    let expected = write_sequence(&path, true);
    let full = std::fs::read(&path).unwrap();
    let mut seen = vec![false; expected.len() + 1];
    for cut in 0..full.len() {
        let (items, _) = read_damaged(&dir.join("cut.mcap"), &full[..cut]);
        seen[items.len()] = true;
    }
    assert!(
        seen.iter().all(|&s| s),
        "every count 0..=n occurs: {seen:?}"
    );
}

#[test]
fn flipped_bytes_never_panic_and_bad_chunks_are_rejected() {
    let dir = scratch("flip");
    let src = dir.join("src.mcap");
    write_raw(
        &src,
        WriteOptions::new().compression(None),
        &layout_messages(),
    );
    let full = std::fs::read(&src).unwrap();
    let (all, _) = read_damaged(&dir.join("whole.mcap"), &full);
    let path = dir.join("flipped.mcap");
    for at in 0..full.len() {
        for mask in [0x01u8, 0x80, 0xFF] {
            let mut bytes = full.clone();
            bytes[at] ^= mask;
            let (items, _) = read_damaged(&path, &bytes);
            assert!(items.len() <= all.len() + 1, "flip {mask:#x} at {at}");
        }
    }
    // A flipped byte inside the (CRC-checked) chunk's points: the chunk is rejected whole.
    let at = full
        .windows(9)
        .position(|w| w == b"os_sensor")
        .expect("a frame id in the chunk");
    let mut bytes = full.clone();
    bytes[at + 40] ^= 0x10;
    let (items, err) = read_damaged(&path, &bytes);
    assert!(items.is_empty());
    match err {
        Some(IoError::Corrupt { msg, offset, .. }) => {
            assert!(msg.contains("CRC"), "{msg}");
            assert!((offset as usize) < at);
        }
        other => panic!("expected Corrupt, got {other:?}"),
    }
}

#[test]
fn record_limit_bounds_memory() {
    let path = scratch("limit").join("seq.mcap");
    write_sequence(&path, true);
    let back = read_with(&path, McapReaderOptions::new().max_record_bytes(300));
    assert!(back.items.len() < 12);
    match &back.errors.last().unwrap().1 {
        IoError::Unsupported { msg, .. } => assert!(msg.contains("max_record_bytes"), "{msg}"),
        e => panic!("expected Unsupported, got {e:?}"),
    }
}

// ---------------------------------------------------------------- Foxglove schemas

#[test]
fn foxglove_transforms_and_clouds_with_any_layout() {
    use foxglove::messages::packed_element_field::NumericType;
    use foxglove::messages::{FrameTransform, FrameTransforms, PackedElementField, PointCloud};
    use lidarpose_std::io::foxglove_msgs::{pose as fox_pose, pose_in_frame, timestamp};

    let path = scratch("foxglove").join("fox.mcap");
    let mut w = SequenceMcapWriter::create_foxglove(&path).unwrap();
    let transform = |child: &str, p: &Isometry3<f64>| {
        let fp = fox_pose(p);
        FrameTransform {
            timestamp: Some(timestamp(77)),
            parent_frame_id: "map".into(),
            child_frame_id: child.into(),
            translation: fp.position,
            rotation: fp.orientation,
        }
    };
    let tfs = FrameTransforms {
        transforms: vec![transform("base", &pose(1)), transform("lidar", &pose(2))],
    };
    w.write_foxglove("/tf", 1_000, &tfs).unwrap();
    // float64 x y z at 8, 16, 0; uint16 intensity at 24; stride 32; a non-identity origin.
    let pts: Vec<[f64; 4]> = (0..5)
        .map(|k| {
            [
                k as f64 * 0.25,
                -(k as f64),
                1e-3 * k as f64,
                100.0 * k as f64,
            ]
        })
        .collect();
    let mut data = vec![0u8; 32 * pts.len()];
    for (p, d) in pts.iter().zip(data.chunks_exact_mut(32)) {
        d[8..16].copy_from_slice(&p[0].to_le_bytes());
        d[16..24].copy_from_slice(&p[1].to_le_bytes());
        d[0..8].copy_from_slice(&p[2].to_le_bytes());
        d[24..26].copy_from_slice(&(p[3] as u16).to_le_bytes());
    }
    let field = |name: &str, offset, t: NumericType| PackedElementField {
        name: name.into(),
        offset,
        r#type: t as i32,
    };
    let cloud = PointCloud {
        timestamp: Some(timestamp(1_500)),
        frame_id: "lidar".into(),
        pose: Some(fox_pose(&pose(4))),
        point_stride: 32,
        fields: vec![
            field("z", 0, NumericType::Float64),
            field("x", 8, NumericType::Float64),
            field("y", 16, NumericType::Float64),
            field("intensity", 24, NumericType::Uint16),
            field("color", 28, NumericType::Unknown),
        ],
        data: data.into(),
    };
    w.write_foxglove("/points", 2_000, &cloud).unwrap();
    let mut no_pose = pose_in_frame(3, "map", &pose(5));
    no_pose.pose = None;
    w.write_foxglove("/gt", 3_000, &no_pose).unwrap();
    w.write_foxglove("/gt", 4_000, &pose_in_frame(4, "map", &pose(6)))
        .unwrap();
    w.finish().unwrap();

    let back = read(&path);
    assert!(back.summary.complete);
    assert_eq!(back.items.len(), 4);
    for (item, (child, p)) in back.items[..2].iter().zip([("base", 1), ("lidar", 2)]) {
        let want = McapItem::Pose {
            topic: "/tf".into(),
            log_time_ns: 1_000,
            stamp_ns: 77,
            parent_frame: "map".into(),
            child_frame: Some(child.into()),
            pose: pose(p),
        };
        assert_eq!(item, &want);
    }
    match &back.items[2] {
        McapItem::Cloud {
            stamp_ns,
            frame_id,
            cloud,
            origin,
            ..
        } => {
            assert_eq!((*stamp_ns, frame_id.as_str()), (1_500, "lidar"));
            assert_eq!(*origin, Some(pose(4)));
            let want: Vec<_> = pts.iter().map(|p| p.map(|v| v as f32)).collect();
            assert_eq!(cloud, &Cloud::unorganized(want, true));
        }
        other => panic!("expected a cloud, got {other:?}"),
    }
    assert_eq!(back.items[3].stamp_ns(), 4);
    assert_eq!(back.errors.len(), 1);
    let (at, e) = &back.errors[0];
    assert_eq!(*at, 3);
    assert!(e.to_string().contains("no `pose`"), "{e}");
    assert!(e.to_string().contains("/gt at log time 3000 ns"), "{e}");
    let t = &back.summary.topics;
    assert_eq!((t["/tf"].messages, t["/tf"].items), (1, 2));
    assert_eq!((t["/gt"].items, t["/gt"].failed), (1, 1));
}

#[test]
fn reader_can_move_to_another_thread() {
    fn send<T: Send>() {}
    send::<McapReader>();
    send::<McapItem>();
}

// ---------------------------------------------------------------- replay past bad messages

/// A replay estimator that needs no model: the pose of each scan is a translation of its
/// stamp, in seconds, along x.
struct StampEstimator;

impl lidarpose_std::replay::Estimator for StampEstimator {
    fn step(&mut self, _points: &[[f32; 3]], t_ns: u64) -> Result<Isometry3<f64>, String> {
        Ok(Isometry3::translation(t_ns as f64 * 1e-9, 0.0, 0.0))
    }
}

#[test]
fn replay_skips_and_counts_an_undecodable_message_unless_asked_to_stop() {
    use lidarpose_std::io::read_tum;
    use lidarpose_std::replay::{run, OnBadInput, Progress, Source};
    use std::sync::atomic::AtomicBool;

    let dir = scratch("replay_skip");
    let input = dir.join("bad_middle.mcap");
    let cloud = |stamp_ns| {
        PointCloud2Msg::from_xyzi(stamp_ns, "lidar", &points(5, 1.0))
            .unwrap()
            .encode()
            .unwrap()
    };
    let mut bad = cloud(2_000_000_000);
    bad.truncate(bad.len() - 9);
    write_raw(
        &input,
        WriteOptions::new(),
        &[
            ("/points", POINTCLOUD2_TYPE, 1, cloud(1_000_000_000)),
            ("/points", POINTCLOUD2_TYPE, 2, bad),
            ("/points", POINTCLOUD2_TYPE, 3, cloud(3_000_000_000)),
        ],
    );
    for (on_bad, stamps) in [
        (OnBadInput::Skip, vec![1.0, 3.0]),
        (OnBadInput::Stop, vec![1.0]),
    ] {
        let mut source = Source::open(&input, None, 100_000_000).unwrap();
        let (tum, out) = (dir.join("poses_tum.txt"), dir.join("estimates.mcap"));
        let mut recorder = Recorder::create(&tum, &out, false).unwrap();
        let mut reported = Vec::new();
        let stats = run(
            &mut source,
            &mut StampEstimator,
            &mut recorder,
            &AtomicBool::new(false),
            on_bad,
            |event| {
                if let Progress::Skipped(e) = event {
                    reported.push(e.to_string());
                }
            },
        )
        .unwrap();
        recorder.finish().unwrap();
        assert_eq!(stats.scans, stamps.len(), "{on_bad:?}");
        match on_bad {
            OnBadInput::Skip => {
                assert_eq!((stats.skipped, stats.input_error.as_deref()), (1, None));
                assert_eq!(reported.len(), 1);
                assert!(reported[0].contains("log time 2 ns"), "{}", reported[0]);
            }
            OnBadInput::Stop => {
                assert_eq!(stats.skipped, 0);
                assert!(reported.is_empty());
                let e = stats.input_error.as_deref().expect("the replay stopped");
                assert!(e.contains("/points") && e.contains("log time 2 ns"), "{e}");
            }
        }
        // The outputs are whole: the TUM file holds the scans before (and, skipping, after)
        // the bad one; the MCAP is finished.
        let got: Vec<f64> = read_tum(&tum).unwrap().iter().map(|(t, _)| *t).collect();
        assert_eq!(got, stamps, "{on_bad:?}");
        let (_, summary) = read_ok(&out);
        assert_eq!(summary.items(ItemKind::Pose) as usize, 2 * stamps.len());
    }
}
