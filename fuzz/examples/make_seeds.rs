//! Writes the seed corpora of the fuzz targets, small valid inputs of each kind (each under
//! 64 KB), into `fuzz/corpus/<target>/`:
//!
//! ```text
//! cd fuzz && cargo run --release --example make_seeds
//! ```
//!
//! With `shared/data/scans` beside the repository, a 256-point slice of a real scan is added
//! to each cloud corpus too; with `shared/data/trajectories`, the first lines of real TUM
//! trajectories join the `tum` corpus.

// Seeds of the MCAP, trajectory, KITTI .bin and CSV targets (a subfolder, so that cargo does
// not take it for an example of its own).
#[path = "make_seeds/more.rs"]
mod seeds_more;

use lidarpose_std::io::cloud::{encode_pcd, encode_ply, read_pcd, Cloud, PcdEncoding, PlyEncoding};
use lidarpose_std::io::PointCloud2Msg;
use std::path::Path;

fn main() {
    let corpus = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus");
    let awkward = Cloud {
        points: vec![
            [1.0, -2.5, 3.25, 0.0],
            [f32::NAN, f32::NAN, f32::NAN, 7.0],
            [-0.0, 0.0, -0.0, -0.0],
            [f32::from_bits(1), f32::MAX, f32::MIN, 255.0],
            [f32::INFINITY, f32::NEG_INFINITY, 0.1, 1.0 / 3.0],
            [123456.79, -9.8765e-5, 6.02e23, 42.0],
        ],
        has_intensity: true,
        width: 3,
        height: 2,
    };
    let single = Cloud::unorganized(vec![[0.5, 1.5, -2.0, 9.0]], true);
    let empty = Cloud::unorganized(Vec::new(), true);
    let scan = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/scans/251370668.pcd");
    let real = read_pcd(&scan)
        .ok()
        .map(|c| Cloud::unorganized(c.points[..256].to_vec(), true));
    if real.is_none() {
        eprintln!("{} is missing: no real-scan seeds", scan.display());
    }

    let mut clouds = vec![
        ("awkward", &awkward),
        ("single", &single),
        ("empty", &empty),
    ];
    if let Some(real) = &real {
        clouds.push(("scan256", real));
    }
    let write = |target: &str, name: String, bytes: &[u8]| {
        assert!(bytes.len() < 64 * 1024, "{name}: {} bytes", bytes.len());
        let dir = corpus.join(target);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(name), bytes).unwrap();
    };

    for (name, cloud) in &clouds {
        for (enc, tag) in [
            (PcdEncoding::Ascii, "ascii"),
            (PcdEncoding::Binary, "binary"),
            (PcdEncoding::BinaryCompressed, "compressed"),
        ] {
            write(
                "pcd",
                format!("{name}_{tag}.pcd"),
                &encode_pcd(cloud, enc).unwrap(),
            );
        }
        for (enc, tag) in [
            (PlyEncoding::Ascii, "ascii"),
            (PlyEncoding::BinaryLittleEndian, "le"),
            (PlyEncoding::BinaryBigEndian, "be"),
        ] {
            write(
                "ply",
                format!("{name}_{tag}.ply"),
                &encode_ply(cloud, enc).unwrap(),
            );
        }
        let msg = PointCloud2Msg::from_xyzi(1_700_000_000_123_456_789, "velodyne", &cloud.points)
            .unwrap();
        write("pointcloud2", format!("{name}.cdr"), &msg.encode().unwrap());
    }

    // Other layouts the readers take: PCD v0.6 with F 8, padding, a counted field and a U 2
    // `i`; PLY with doubles, a uchar intensity and a face list.
    write(
        "pcd",
        "layout_v06_ascii.pcd".to_string(),
        b"# .PCD v.6\nVERSION .6\nFIELDS rgb x _ y z normal i\nSIZE 4 8 1 8 8 4 2\n\
          TYPE F F U F F F U\nCOUNT 1 1 2 1 1 3 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n\
          0 1.5 7 7 -2 3 0 0 1 65535\n0 nan 7 7 nan nan 0 0 1 1\n",
    );
    write(
        "ply",
        "layout_faces_ascii.ply".to_string(),
        b"ply\nformat ascii 1.0\ncomment by hand\nelement vertex 3\nproperty double x\n\
          property double y\nproperty double z\nproperty float nx\nproperty uchar intensity\n\
          element face 2\nproperty list uchar int vertex_indices\nend_header\n\
          0.1 0.2 0.3 9 255\nnan -inf 1e-50 0 0\n-1 2 3 4 7\n3 0 1 2\n0\n",
    );
    // A PointCloud2 flagged big-endian, with x y z only (decodes; to_xyzi refuses it).
    let mut msg = PointCloud2Msg::from_xyzi(5, "map", &single.points).unwrap();
    msg.fields.truncate(3);
    msg.is_bigendian = true;
    write(
        "pointcloud2",
        "no_intensity.cdr".to_string(),
        &msg.encode().unwrap(),
    );
    let clouds: Vec<(&str, &Cloud)> = clouds.into_iter().collect();
    seeds_more::write_all(&corpus, &clouds, &write);
    println!("seeds written under {}", corpus.display());
}
