//! CDR encoding of ROS 2 messages, the real HDL-32E MCAP fixtures, and
//! `SequenceMcapWriter`.

mod common;
use common::{points, pose};

use lidarpose_std::io::cdr::CDR_LE_HEADER;
use lidarpose_std::io::ros2::{
    PointCloud2Msg, PointField, PoseStampedMsg, POINTCLOUD2_SCHEMA, POINTCLOUD2_TYPE,
    POSE_STAMPED_SCHEMA, POSE_STAMPED_TYPE,
};
use lidarpose_std::io::{IoError, SequenceMcapWriter};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::path::PathBuf;

#[path = "../../tests/support/prerequisites.rs"]
mod prerequisites;

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("io_mcap_{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The bytes of fixture `rel` (under shared/data), or `None` when it is missing and
/// `LIDARPOSE_REQUIRE_FIXTURES` is not set (`prerequisites::fixture`).
fn fixture(rel: &str) -> Option<Vec<u8>> {
    prerequisites::fixture_bytes(rel)
}

// ---------------------------------------------------------------- CDR messages

#[test]
fn pose_stamped_bytes_follow_cdr_alignment() {
    let msg = PoseStampedMsg {
        stamp_ns: 1_500_000_000,
        frame_id: "w".into(),
        pose: Isometry3::from_parts(
            Translation3::new(1.0, 2.0, 3.0),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 1.0),
        ),
    };
    let b = msg.encode().unwrap();
    assert_eq!(b.len(), 4 + 8 + 4 + 2 + 2 + 7 * 8);
    assert_eq!(b[..4], CDR_LE_HEADER);
    assert_eq!(b[4..8], 1i32.to_le_bytes());
    assert_eq!(b[8..12], 500_000_000u32.to_le_bytes());
    assert_eq!(b[12..16], 2u32.to_le_bytes());
    assert_eq!(b[16..20], [b'w', 0, 0, 0], "NUL, then padding to 8");
    assert_eq!(b[20..28], 1.0f64.to_le_bytes());
    assert_eq!(b[68..76], msg.pose.rotation.w.to_le_bytes());
    assert_eq!(PoseStampedMsg::decode(&b).unwrap(), msg);
}

#[test]
fn pose_stamped_round_trip_is_exact() {
    for i in 0..20 {
        let msg = PoseStampedMsg {
            stamp_ns: 1_700_000_000_123_456_789 / 1000 + i as u64,
            frame_id: "map".repeat(i % 4),
            pose: pose(i),
        };
        let back = PoseStampedMsg::decode(&msg.encode().unwrap()).unwrap();
        assert_eq!(back, msg);
        assert_eq!(back.pose.rotation.coords, msg.pose.rotation.coords);
    }
}

#[test]
fn big_endian_pose_stamped_decodes() {
    let mut b = vec![0x00, 0x00, 0x00, 0x00];
    b.extend_from_slice(&7i32.to_be_bytes());
    b.extend_from_slice(&42u32.to_be_bytes());
    b.extend_from_slice(&4u32.to_be_bytes());
    b.extend_from_slice(b"odo\0");
    for v in [1.0f64, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0] {
        b.extend_from_slice(&v.to_be_bytes());
    }
    let msg = PoseStampedMsg::decode(&b).unwrap();
    assert_eq!(msg.stamp_ns, 7_000_000_042);
    assert_eq!(msg.frame_id, "odo");
    assert_eq!(msg.pose, Isometry3::translation(1.0, 2.0, 3.0));
}

#[test]
fn corrupt_messages_are_cdr_errors() {
    let good = PoseStampedMsg {
        stamp_ns: 3,
        frame_id: "w".into(),
        pose: pose(2),
    }
    .encode()
    .unwrap();
    let cdr_err = |b: &[u8]| match PoseStampedMsg::decode(b) {
        Err(IoError::Cdr {
            msg_type, offset, ..
        }) => {
            assert_eq!(msg_type, POSE_STAMPED_TYPE);
            offset
        }
        other => panic!("expected a CDR error, got {other:?}"),
    };
    // Truncated.
    assert_eq!(cdr_err(&good[..good.len() - 1]), 68);
    assert_eq!(cdr_err(&good[..2]), 0);
    // Not plain CDR (e.g. XCDR2 `00 07`).
    let mut b = good.clone();
    b[1] = 0x07;
    assert_eq!(cdr_err(&b), 0);
    // Trailing non-padding bytes are never dropped silently; zero padding is accepted.
    let mut b = good.clone();
    b.extend_from_slice(&[0, 0, 0]);
    assert!(PoseStampedMsg::decode(&b).is_ok());
    b.push(0);
    cdr_err(&b);
    let mut b = good.clone();
    b.push(9);
    cdr_err(&b);
    // Negative seconds; nanoseconds ≥ 1e9.
    let mut b = good.clone();
    b[4..8].copy_from_slice(&(-1i32).to_le_bytes());
    cdr_err(&b);
    let mut b = good.clone();
    b[8..12].copy_from_slice(&1_000_000_000u32.to_le_bytes());
    cdr_err(&b);
    // A string longer than the message.
    let mut b = good.clone();
    b[12..16].copy_from_slice(&1000u32.to_le_bytes());
    assert_eq!(cdr_err(&b), 12);
    // A zero quaternion.
    let mut b = good.clone();
    b[44..76].fill(0);
    cdr_err(&b);
}

#[test]
fn stamps_past_int32_seconds_cannot_be_encoded() {
    let msg = PoseStampedMsg {
        stamp_ns: (i32::MAX as u64 + 1) * 1_000_000_000,
        frame_id: String::new(),
        pose: Isometry3::identity(),
    };
    assert!(matches!(msg.encode(), Err(IoError::InvalidData(_))));
    let ok = PoseStampedMsg {
        stamp_ns: msg.stamp_ns - 1,
        ..msg
    };
    assert_eq!(PoseStampedMsg::decode(&ok.encode().unwrap()).unwrap(), ok);
}

#[test]
fn point_cloud_from_xyzi_layout_and_round_trip() {
    let mut pts = points(7, 0.5);
    pts[3] = [f32::NAN, 1.0, 2.0, 3.0];
    let msg = PointCloud2Msg::from_xyzi(1_100_000_000, "velodyne", &pts).unwrap();
    assert_eq!(
        (msg.height, msg.width, msg.point_step, msg.row_step),
        (1, 7, 16, 112)
    );
    let names: Vec<_> = msg.fields.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["x", "y", "z", "intensity"]);
    for (i, f) in msg.fields.iter().enumerate() {
        assert_eq!(
            (f.offset, f.datatype, f.count),
            (4 * i as u32, PointField::FLOAT32, 1)
        );
    }
    assert!(!msg.is_bigendian);
    assert!(!msg.is_dense, "a NaN point makes the cloud not dense");
    let back = PointCloud2Msg::decode(&msg.encode().unwrap()).unwrap();
    assert_eq!(back, msg);
    let xyzi = back.to_xyzi().unwrap();
    assert!(xyzi[3][0].is_nan());
    assert_eq!(xyzi[..3], pts[..3]);
    assert_eq!(xyzi[4..], pts[4..]);
    let xyz = back.to_xyz().unwrap();
    assert_eq!(
        xyz[6],
        [pts[6][0] as f64, pts[6][1] as f64, pts[6][2] as f64]
    );
    let dense = PointCloud2Msg::from_xyzi(0, "", &points(3, 0.0)).unwrap();
    assert!(dense.is_dense);
}

#[test]
fn to_xyz_reads_big_endian_f64_organized_layouts() {
    // 2 × 3 organized cloud, point_step 32 (z, pad, x, y as f64 big-endian), rows padded to 100.
    let (h, w, step, row) = (2u32, 3u32, 32u32, 100u32);
    let mut data = vec![0xEEu8; (h * row) as usize];
    let mut expected = Vec::new();
    for r in 0..h as usize {
        for c in 0..w as usize {
            let p = [r as f64 + 0.5, c as f64 * -2.0, 1e300 * (r + c) as f64];
            let p = if (r, c) == (1, 1) { [f64::NAN; 3] } else { p };
            let at = r * row as usize + c * step as usize;
            data[at..at + 8].copy_from_slice(&p[2].to_be_bytes());
            data[at + 16..at + 24].copy_from_slice(&p[0].to_be_bytes());
            data[at + 24..at + 32].copy_from_slice(&p[1].to_be_bytes());
            expected.push(p);
        }
    }
    let field = |name: &str, offset| PointField {
        name: name.into(),
        offset,
        datatype: PointField::FLOAT64,
        count: 1,
    };
    let mut msg = PointCloud2Msg {
        stamp_ns: 5,
        frame_id: "lidar".into(),
        height: h,
        width: w,
        fields: vec![field("z", 0), field("x", 16), field("y", 24)],
        is_bigendian: true,
        point_step: step,
        row_step: row,
        data,
        is_dense: false,
    };
    let xyz = msg.to_xyz().unwrap();
    assert_eq!(xyz.len(), 6);
    for (got, want) in xyz.iter().zip(&expected) {
        if want[0].is_nan() {
            assert!(got.iter().all(|v| v.is_nan()));
        } else {
            assert_eq!(got, want);
        }
    }
    assert_eq!(PointCloud2Msg::decode(&msg.encode().unwrap()).unwrap(), msg);
    // No intensity field.
    assert!(matches!(msg.to_xyzi(), Err(IoError::InvalidData(_))));
    // Layout errors.
    msg.data.pop();
    assert!(msg.to_xyz().unwrap_err().to_string().contains("199 bytes"));
    msg.data.push(0);
    msg.fields[1].datatype = PointField::INT16;
    assert!(msg.to_xyz().unwrap_err().to_string().contains("datatype 3"));
    msg.fields[1].datatype = PointField::FLOAT64;
    msg.fields[2].offset = 25;
    assert!(msg.to_xyz().unwrap_err().to_string().contains("offset 25"));
    msg.fields[2].offset = 24;
    msg.row_step = 95;
    assert!(msg.to_xyz().is_err());
    msg.row_step = 100;
    msg.fields.remove(0);
    assert!(msg
        .to_xyz()
        .unwrap_err()
        .to_string()
        .contains("no field `z`"));
}

// ---------------------------------------------------------------- real fixtures

/// Every message of an MCAP file.
fn read_all(bytes: &[u8]) -> Vec<mcap::Message<'_>> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .collect::<Result<Vec<_>, _>>()
        .unwrap()
}

/// Checks one of the two HDL-32E fixtures and returns its decoded clouds.
fn check_hdl32(rel: &str) -> Option<Vec<PointCloud2Msg>> {
    let bytes = fixture(rel)?;
    let messages = read_all(&bytes);
    assert_eq!(messages.len(), 2);
    let mut clouds = Vec::new();
    for (m, (stamp, count)) in messages
        .iter()
        .zip([(1_000_000_000, 69_088), (1_100_000_000, 69_792)])
    {
        assert_eq!(m.channel.topic, "/velodyne_points");
        assert_eq!(m.channel.message_encoding, "cdr");
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.name, POINTCLOUD2_TYPE);
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(
            std::str::from_utf8(&schema.data).unwrap(),
            POINTCLOUD2_SCHEMA,
            "our schema text is byte for byte the official writer's"
        );

        let msg = PointCloud2Msg::decode(&m.data).unwrap();
        assert_eq!(msg.stamp_ns, stamp);
        assert_eq!(msg.frame_id, "velodyne");
        assert_eq!(msg.len(), count);
        assert_eq!((msg.height, msg.width), (1, count as u32));
        assert_eq!(msg.point_step, 16);
        assert_eq!(msg.row_step, 16 * count as u32);
        assert_eq!(msg.data.len(), 16 * count);
        let layout: Vec<_> = msg
            .fields
            .iter()
            .map(|f| (f.name.as_str(), f.offset, f.datatype, f.count))
            .collect();
        assert_eq!(
            layout,
            [
                ("x", 0, 7, 1),
                ("y", 4, 7, 1),
                ("z", 8, 7, 1),
                ("intensity", 12, 7, 1)
            ]
        );
        assert!(!msg.is_bigendian);
        assert_eq!(
            msg.encode().unwrap(),
            &m.data[..],
            "re-encoding is byte exact"
        );

        let pts = msg.to_xyzi().unwrap();
        assert_eq!(pts.len(), count);
        let finite = pts
            .iter()
            .filter(|p| p.iter().all(|v| v.is_finite()))
            .count();
        assert_eq!(finite, count);
        // A real 32-beam scan: ranges of metres to tens of metres around the sensor.
        let max_range = pts
            .iter()
            .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
            .fold(0.0f32, f32::max);
        assert!(
            max_range > 10.0 && max_range < 200.0,
            "max range {max_range}"
        );
        let xyz = msg.to_xyz().unwrap();
        assert_eq!(
            xyz[100],
            [pts[100][0] as f64, pts[100][1] as f64, pts[100][2] as f64]
        );
        clouds.push(msg);
    }
    Some(clouds)
}

#[test]
fn real_hdl32_uncompressed_fixture() {
    let Some(clouds) = check_hdl32("mcap/hdl32_two_scans_uncompressed.mcap") else {
        return;
    };
    // The same points as the fixture's source PCD files (binary x y z intensity f32).
    for (cloud, pcd) in clouds
        .iter()
        .zip(["scans/251370668.pcd", "scans/251371071.pcd"])
    {
        let Some(pcd) = fixture(pcd) else { return };
        let start = pcd.len() - cloud.data.len();
        assert!(pcd[..start].ends_with(b"DATA binary\n"));
        assert!(pcd[start..] == cloud.data[..], "points differ from the PCD");
    }
}

#[test]
fn real_hdl32_zstd_fixture_matches_uncompressed() {
    let Some(zstd) = check_hdl32("mcap/hdl32_two_scans_zstd.mcap") else {
        return;
    };
    let Some(plain) = check_hdl32("mcap/hdl32_two_scans_uncompressed.mcap") else {
        return;
    };
    assert_eq!(zstd, plain);
}

// ---------------------------------------------------------------- SequenceMcapWriter

#[test]
fn sequence_mcap_round_trip_with_summary() {
    let path = scratch("round_trip").join("seq.mcap");
    let mut w = SequenceMcapWriter::create(&path).unwrap();
    let stamp = |i: usize| 1_000_000_000 + 100_000_000 * i as u64;
    let clouds: Vec<_> = (0..3).map(|i| points(100 + 50 * i, i as f32)).collect();
    for (i, cloud) in clouds.iter().enumerate() {
        w.write_cloud("/lidar/points", stamp(i), "lidar", cloud)
            .unwrap();
        w.write_pose("/lidar/pose", stamp(i), "world", &pose(i))
            .unwrap();
    }
    assert_eq!(w.messages(), 6);
    assert_eq!(w.finish().unwrap(), 6);

    let bytes = std::fs::read(&path).unwrap();
    let messages = read_all(&bytes);
    assert_eq!(messages.len(), 6);
    let (mut n_clouds, mut n_poses) = (0, 0);
    for m in &messages {
        let schema = m.channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(m.channel.message_encoding, "cdr");
        assert_eq!(m.log_time, m.publish_time);
        match m.channel.topic.as_str() {
            "/lidar/points" => {
                assert_eq!(schema.name, POINTCLOUD2_TYPE);
                assert_eq!(&schema.data[..], POINTCLOUD2_SCHEMA.as_bytes());
                let msg = PointCloud2Msg::decode(&m.data).unwrap();
                assert_eq!(msg.stamp_ns, stamp(n_clouds));
                assert_eq!(m.log_time, stamp(n_clouds));
                assert_eq!(m.sequence as usize, n_clouds);
                assert_eq!(msg.frame_id, "lidar");
                assert_eq!(msg.to_xyzi().unwrap(), clouds[n_clouds]);
                n_clouds += 1;
            }
            "/lidar/pose" => {
                assert_eq!(schema.name, POSE_STAMPED_TYPE);
                assert_eq!(&schema.data[..], POSE_STAMPED_SCHEMA.as_bytes());
                let msg = PoseStampedMsg::decode(&m.data).unwrap();
                assert_eq!(msg.stamp_ns, stamp(n_poses));
                assert_eq!(msg.frame_id, "world");
                assert_eq!(msg.pose, pose(n_poses));
                n_poses += 1;
            }
            t => panic!("unexpected topic {t}"),
        }
    }
    assert_eq!((n_clouds, n_poses), (3, 3));

    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 6);
    assert_eq!((stats.channel_count, stats.schema_count), (2, 2));
    assert_eq!(stats.message_start_time, stamp(0));
    assert_eq!(stats.message_end_time, stamp(2));
    assert_eq!(summary.channels.len(), 2);
    assert!(!summary.chunk_indexes.is_empty());
    assert!(summary
        .chunk_indexes
        .iter()
        .all(|c| c.compression == "zstd"));
}

#[test]
fn sequence_mcap_is_readable_after_a_crash() {
    let path = scratch("crash").join("seq.mcap");
    let mut w = SequenceMcapWriter::create(&path).unwrap();
    w.write_cloud("/points", 1, "lidar", &points(10, 0.0))
        .unwrap();
    w.write_pose("/pose", 1, "world", &pose(1)).unwrap();
    // No finish and no destructor (as after a crash): the flushed chunks must be complete.
    std::mem::forget(w);
    let bytes = std::fs::read(&path).unwrap();
    // No summary and no end magic ...
    let summary = mcap::Summary::read(&bytes);
    assert!(
        matches!(summary, Err(mcap::McapError::BadMagic)),
        "{summary:?}"
    );
    // ... but both messages stream back before the reader reports the missing end.
    let mut ok = Vec::new();
    let mut end_error = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        match m {
            Ok(m) => ok.push(m),
            Err(e) => {
                end_error = Some(e);
                break;
            }
        }
    }
    assert_eq!(ok.len(), 2);
    assert!(
        end_error.is_some(),
        "a reader must notice the unfinished file"
    );
    assert_eq!(
        PointCloud2Msg::decode(&ok[0].data)
            .unwrap()
            .to_xyzi()
            .unwrap(),
        points(10, 0.0)
    );
    assert_eq!(PoseStampedMsg::decode(&ok[1].data).unwrap().pose, pose(1));
}

#[test]
fn sequence_mcap_rejects_bad_input() {
    let path = scratch("bad_input").join("seq.mcap");
    let mut w = SequenceMcapWriter::create(&path).unwrap();
    w.write_pose("/pose", 1, "world", &pose(1)).unwrap();
    let err = w
        .write_cloud("/pose", 2, "lidar", &points(3, 0.0))
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("carries geometry_msgs/msg/PoseStamped"),
        "{err}"
    );
    let nan = Isometry3::translation(f64::NAN, 0.0, 0.0);
    assert!(matches!(
        w.write_pose("/pose", 3, "world", &nan),
        Err(IoError::InvalidData(_))
    ));
    assert_eq!(w.messages(), 1);
    assert_eq!(w.finish().unwrap(), 1);
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(read_all(&bytes).len(), 1);
    let missing = scratch("bad_input").join("no/such/dir/x.mcap");
    assert!(matches!(
        SequenceMcapWriter::create(&missing),
        Err(IoError::Io { .. })
    ));
}
