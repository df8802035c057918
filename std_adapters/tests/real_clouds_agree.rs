//! Issue #6, must-show 1: the two real HDL-32E scans recorded as ROS 2 PointCloud2 in MCAP
//! (zstd and uncompressed) give the same points, bit for bit, as the matching binary PCDs.

use lidarpose_std::io::cloud::{read_pcd, Cloud};
use lidarpose_std::io::mcap_in::{McapItem, McapReader};
use std::path::Path;

#[path = "../../tests/support/prerequisites.rs"]
mod prerequisites;

fn clouds(path: &Path) -> Vec<(u64, Cloud)> {
    McapReader::open(path)
        .unwrap_or_else(|e| panic!("{e}"))
        .filter_map(|item| match item.unwrap_or_else(|e| panic!("{e}")) {
            McapItem::Cloud {
                stamp_ns, cloud, ..
            } => Some((stamp_ns, cloud)),
            McapItem::Pose { .. } => None,
        })
        .collect()
}

fn bits(c: &Cloud) -> Vec<[u32; 4]> {
    c.points.iter().map(|p| p.map(f32::to_bits)).collect()
}

#[test]
fn hdl32_mcap_scans_equal_the_binary_pcds() {
    let pcds = ["scans/251370668.pcd", "scans/251371071.pcd"];
    let mcaps = [
        "mcap/hdl32_two_scans_zstd.mcap",
        "mcap/hdl32_two_scans_uncompressed.mcap",
    ];
    let Some(files) = pcds
        .iter()
        .chain(&mcaps)
        .map(|f| prerequisites::fixture(f))
        .collect::<Option<Vec<_>>>()
    else {
        return;
    };
    let (pcd_paths, mcap_paths) = files.split_at(pcds.len());
    let want: Vec<Cloud> = pcd_paths
        .iter()
        .map(|f| read_pcd(f).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    assert_eq!((want[0].len(), want[1].len()), (69_088, 69_792));
    for (mcap, path) in mcaps.iter().zip(mcap_paths) {
        let got = clouds(path);
        assert_eq!(got.len(), 2, "{mcap}");
        assert_eq!(
            (got[0].0, got[1].0),
            (1_000_000_000, 1_100_000_000),
            "{mcap}"
        );
        for ((_, g), w) in got.iter().zip(&want) {
            assert!(g.has_intensity && w.has_intensity);
            assert_eq!(bits(g), bits(w), "{mcap}: points differ from the PCD");
        }
    }
}
