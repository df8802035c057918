//! Seeds of the `mcap`, `tum`, `kitti_poses`, `kitti_bin` and `csv` targets: small valid
//! inputs of each kind (every MCAP compression and layout the reader takes, both ROS 2 and
//! Foxglove schemas, two channels sharing a topic), plus a few awkward-but-valid texts.

use lidarpose_std::io::cloud::Cloud;
use lidarpose_std::io::ros2::{
    PointCloud2Msg, PoseStampedMsg, POINTCLOUD2_SCHEMA, POINTCLOUD2_TYPE, POSE_STAMPED_SCHEMA,
    POSE_STAMPED_TYPE,
};
use lidarpose_std::io::{format_kitti_pose, format_tum_line, SequenceMcapWriter};
use lidarpose_std::replay::Recorder;
use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use std::collections::BTreeMap;
use std::path::Path;

type Write<'a> = dyn Fn(&str, String, &[u8]) + 'a;

fn pose(k: u32) -> Isometry3<f64> {
    let k = f64::from(k);
    Isometry3::from_parts(
        Translation3::new(0.5 * k, -1.25 * k, 1e-3 * k),
        UnitQuaternion::from_euler_angles(0.1 * k, -0.2 * k, 0.3 * k),
    )
}

pub fn write_all(corpus: &Path, clouds: &[(&str, &Cloud)], write: &Write<'_>) {
    trajectories(write);
    for (name, cloud) in clouds {
        let mut bin = Vec::new();
        for p in &cloud.points {
            for v in p {
                bin.extend_from_slice(&v.to_le_bytes());
            }
        }
        write("kitti_bin", format!("{name}.bin"), &bin);
        let mut csv = String::from("x,y,z,intensity\n");
        let mut xyz = String::new();
        for p in &cloud.points {
            csv.push_str(&format!("{},{},{},{}\n", p[0], p[1], p[2], p[3]));
            xyz.push_str(&format!("{} {} {}\n", p[0], p[1], p[2]));
        }
        write("csv", format!("{name}_header.csv"), csv.as_bytes());
        write("csv", format!("{name}_xyz.csv"), xyz.as_bytes());
    }
    write(
        "csv",
        "awkward_text.csv".into(),
        "\u{feff}# a comment\n\n\"X\" , \"Y\" ,Z, nx ,I\n1,2,3,0,4\nnan,inf,-inf,1,-0\n  \
         1e-45 , 3.4e38 ,-0.0, 7, 255 \n"
            .as_bytes(),
    );
    mcaps(corpus, clouds, write);
}

fn trajectories(write: &Write<'_>) {
    let mut tum = String::from("# timestamp tx ty tz qx qy qz qw\n\n");
    let mut kitti = String::new();
    for k in 0..6 {
        tum.push_str(&format_tum_line(
            1_305_031_098.665_9 + f64::from(k) * 0.1,
            &pose(k),
        ));
        tum.push('\n');
        kitti.push_str(&format_kitti_pose(&pose(k)));
        kitti.push('\n');
    }
    write("tum", "synthetic.txt".into(), tum.as_bytes());
    // Not unit quaternions (normalized on reading), tabs, exponents, a negative zero.
    write(
        "tum",
        "awkward.txt".into(),
        b"0 0 0 0 0 0 0 2\n1e-3\t-0\t1E2\t+3.5\t0.5 0.5 0.5 0.5\n# c\n2 1 2 3 0 0 1e-300 1\n",
    );
    write("kitti_poses", "synthetic.txt".into(), kitti.as_bytes());
    write(
        "kitti_poses",
        "identity_blank_lines.txt".into(),
        b"1 0 0 0 0 1 0 0 0 0 1 0\n\n1.000001 0 0 5 0 0.999999 0 -5 0 0 1 1e10\n",
    );
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/trajectories");
    for name in ["freiburg1_xyz-groundtruth.txt", "fr2_desk_ORB.txt"] {
        match std::fs::read_to_string(dir.join(name)) {
            Ok(text) => {
                let head: String = text.lines().take(60).map(|l| format!("{l}\n")).collect();
                write("tum", format!("real_{name}"), head.as_bytes());
            }
            Err(e) => eprintln!("{}: {e}: no real trajectory seed", dir.join(name).display()),
        }
    }
}

/// A ROS 2 file through the mcap crate's writer: `messages` are (topic, schema, CDR bytes);
/// each (topic, schema) pair gets a channel, so one topic may have two.
fn raw_mcap(options: WriteOptions, messages: &[(&str, &str, Vec<u8>)]) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    let mut w = options.profile("ros2").create(&mut out).unwrap();
    let mut channels = BTreeMap::new();
    for (seq, (topic, schema, data)) in messages.iter().enumerate() {
        let id = *channels.entry((*topic, *schema)).or_insert_with(|| {
            let text = match *schema {
                POINTCLOUD2_TYPE => POINTCLOUD2_SCHEMA,
                POSE_STAMPED_TYPE => POSE_STAMPED_SCHEMA,
                _ => "",
            };
            let s = w.add_schema(schema, "ros2msg", text.as_bytes()).unwrap();
            w.add_channel(s, topic, "cdr", &BTreeMap::new()).unwrap()
        });
        let t = 1_000 * seq as u64;
        let header = MessageHeader {
            channel_id: id,
            sequence: seq as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    out.into_inner()
}

fn mcaps(corpus: &Path, clouds: &[(&str, &Cloud)], write: &Write<'_>) {
    let small: Vec<&Cloud> = clouds
        .iter()
        .filter(|(name, _)| *name != "scan256")
        .map(|(_, c)| *c)
        .collect();
    let cdr = |c: &Cloud, t| {
        PointCloud2Msg::from_xyzi(t, "lidar", &c.points)
            .unwrap()
            .encode()
            .unwrap()
    };
    let pose_cdr = |k| {
        PoseStampedMsg {
            stamp_ns: 10 + u64::from(k),
            frame_id: "map".into(),
            pose: pose(k),
        }
        .encode()
        .unwrap()
    };
    let mut messages = Vec::new();
    for (k, c) in small.iter().enumerate() {
        messages.push(("/points", POINTCLOUD2_TYPE, cdr(c, k as u64)));
        messages.push(("/pose", POSE_STAMPED_TYPE, pose_cdr(k as u32)));
    }
    // A second channel on `/points` with another type, and a type that is not decoded.
    messages.push(("/points", POSE_STAMPED_TYPE, pose_cdr(7)));
    messages.push((
        "/other",
        "std_msgs/msg/String",
        vec![0, 1, 0, 0, 2, 0, 0, 0, b'x', 0],
    ));
    let variants = [
        (
            "zstd",
            WriteOptions::new().compression(Some(Compression::Zstd)),
        ),
        (
            "lz4",
            WriteOptions::new().compression(Some(Compression::Lz4)),
        ),
        ("uncompressed", WriteOptions::new().compression(None)),
        ("unchunked", WriteOptions::new().use_chunks(false)),
        (
            "tiny_chunks_no_crc",
            WriteOptions::new()
                .compression(Some(Compression::Lz4))
                .chunk_size(Some(64))
                .calculate_chunk_crcs(false),
        ),
    ];
    for (name, options) in variants {
        write(
            "mcap",
            format!("ros2_{name}.mcap"),
            &raw_mcap(options, &messages),
        );
    }

    // Through this crate's writers: a ROS 2 sequence (clouds, poses, a TF) and a replay's
    // Foxglove output (PoseInFrame, PosesInFrame, FrameTransform, PointCloud).
    let dir = std::env::temp_dir().join(format!("lidarpose-seeds-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let seq = dir.join("seq.mcap");
    let mut w = SequenceMcapWriter::create(&seq).unwrap();
    for (k, c) in small.iter().enumerate() {
        let t = 100 + k as u64;
        w.write_cloud("/velodyne_points", t, "velodyne", &c.points)
            .unwrap();
        w.write_pose("/gt", t, "map", &pose(k as u32)).unwrap();
        w.write_transform("/tf", t, "map", "velodyne", &pose(k as u32))
            .unwrap();
    }
    w.finish().unwrap();
    write(
        "mcap",
        "sequence_writer.mcap".into(),
        &std::fs::read(&seq).unwrap(),
    );
    let fox = dir.join("fox.mcap");
    let mut r = Recorder::create(&dir.join("poses.txt"), &fox, true).unwrap();
    for k in 0..3u32 {
        let pts: Vec<[f32; 3]> = small[0].points.iter().map(|p| [p[0], p[1], p[2]]).collect();
        r.record(
            u64::from(k) * 100,
            f64::from(k) * 1e-7,
            &pose(k),
            Some(&pose(k + 1)),
            &pts,
        )
        .unwrap();
    }
    r.finish().unwrap();
    write(
        "mcap",
        "recorder_foxglove.mcap".into(),
        &std::fs::read(&fox).unwrap(),
    );
    let _ = std::fs::remove_dir_all(&dir);

    // The small shared fixture of a chunk never closed (a crashed writer).
    let shared = corpus.join("../../../shared/data/mcap/chunk_not_closed.mcap");
    match std::fs::read(&shared) {
        Ok(bytes) => write("mcap", "chunk_not_closed.mcap".into(), &bytes),
        Err(e) => eprintln!("{}: {e}", shared.display()),
    }
}
