//! The dataset plan splits by terrain, and a simulated sequence writes consistent outputs:
//! KITTI folder, TUM poses, MCAP, and tensors made by the core projector.

use lidarpose_core::{Projector, RelativePose};
use lidarpose_std::io::{read_kitti_poses, read_tum, KittiSequence};
use lidarpose_std::sim::dataset::{DatasetConfig, Split};
use lidarpose_std::sim::scenario::{default_sensor, flight, terrain};
use lidarpose_std::sim::sequence::{run_sequence, SequenceOutputs};
use lidarpose_std::sim::Scenario;
use std::collections::{HashMap, HashSet};
use std::path::PathBuf;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lidarpose-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn read_npy_f32(path: &std::path::Path) -> (Vec<u64>, Vec<f32>) {
    let bytes = std::fs::read(path).unwrap();
    let npy = npyz::NpyFile::new(&bytes[..]).unwrap();
    (npy.shape().to_vec(), npy.into_vec::<f32>().unwrap())
}

#[test]
fn the_paper_sized_plan_splits_by_terrain() {
    let groups = DatasetConfig::default().plan();
    let all: Vec<_> = groups.iter().flatten().collect();
    assert_eq!(all.len(), 120);
    let mut split_of: HashMap<u64, Split> = HashMap::new();
    for s in &all {
        // A terrain belongs to exactly one split.
        assert_eq!(
            *split_of.entry(s.terrain_seed).or_insert(s.split),
            s.split,
            "{}",
            s.name
        );
    }
    for scenario in ["lunar-descent", "drone-mockup"] {
        let mine: Vec<_> = all.iter().filter(|s| s.scenario == scenario).collect();
        assert_eq!(mine.len(), 60);
        for split in [Split::Train, Split::Val, Split::Test] {
            let terrains: HashSet<u64> = mine
                .iter()
                .filter(|s| s.split == split)
                .map(|s| s.terrain_seed)
                .collect();
            assert!(!terrains.is_empty(), "{scenario}: no {split:?} terrain");
        }
    }
    let names: HashSet<&str> = all.iter().map(|s| s.name.as_str()).collect();
    assert_eq!(names.len(), 120, "names are unique");
    assert_eq!(
        DatasetConfig::default().plan(),
        groups,
        "the plan is deterministic"
    );
}

#[test]
fn a_sequence_writes_consistent_outputs() {
    let scenario = Scenario::DroneMockup;
    let terrain = terrain(scenario, 3).unwrap();
    let trajectory = flight(scenario, 4, &terrain);
    let projection = scenario.profile().projection();
    let dir = temp_dir("sequence");
    let outputs = SequenceOutputs {
        kitti: true,
        tum: true,
        mcap: true,
        tensors: Some(projection),
        align: Some(scenario.profile().alignment()),
    };
    let mut calls = 0;
    let summary = run_sequence(
        &terrain,
        default_sensor(scenario),
        &trajectory,
        4,
        &dir,
        &outputs,
        |_, _| calls += 1,
    )
    .unwrap();
    assert_eq!(calls, summary.frames);
    assert!(summary.frames > 100 && summary.pairs == summary.frames - 1 && summary.refused == 0);

    let kitti = KittiSequence::open(&dir).unwrap();
    assert_eq!(kitti.len(), summary.frames);
    let poses = read_kitti_poses(&dir.join("poses.txt")).unwrap();
    let tum = read_tum(&dir.join("poses_tum.txt")).unwrap();
    assert_eq!(tum.len(), poses.len());
    // W = L(0): the first pose is the identity.
    assert!(poses[0].translation.vector.norm() < 1e-9 && poses[0].rotation.angle() < 1e-9);
    assert!(dir.join("sequence.mcap").metadata().unwrap().len() > 1000);

    let (shape, images) = read_npy_f32(&dir.join("tensors/images.npy"));
    let h6 = 6 * projection.plane_h as u64;
    assert_eq!(
        shape,
        vec![summary.pairs as u64, 1, h6, projection.plane_w as u64]
    );
    let (tshape, targets) = read_npy_f32(&dir.join("tensors/targets.npy"));
    assert_eq!(tshape, vec![summary.pairs as u64, 12]);
    // Targets are the eq. 1 relative poses between consecutive ground-truth poses.
    for k in [1usize, summary.pairs / 2, summary.pairs] {
        let expected = RelativePose::between(&poses[k - 1], &poses[k]).to_eq3();
        let got = &targets[(k - 1) * 12..k * 12];
        for (g, e) in got.iter().zip(expected) {
            assert!((g - e).abs() < 1e-4, "pair {k}: {got:?} vs {expected:?}");
        }
    }
    // The images are the core projector's, from the scans in the KITTI folder.
    let mut projector = Projector::with_owned_storage(projection).unwrap();
    let scan = |i: usize| -> Vec<[f32; 3]> {
        kitti
            .scan(i)
            .unwrap()
            .iter()
            .map(|p| [p[0], p[1], p[2]])
            .collect()
    };
    projector.push(&scan(0)).unwrap();
    projector.push(&scan(1)).unwrap();
    let mut pair = vec![0.0; projection.pair_len()];
    projector.pair().unwrap().copy_to(&mut pair).unwrap();
    assert_eq!(&images[..projection.pair_len()], &pair[..]);
    assert!(pair.iter().filter(|&&v| v > 0.0).count() > 100);
    // The alignment features are the core's, of those images.
    let (ashape, align) = read_npy_f32(&dir.join("tensors/align.npy"));
    assert_eq!(ashape, vec![summary.pairs as u64, 9]);
    let cfg = scenario.profile().alignment();
    let mut aligner =
        lidarpose_core::align::Aligner::new(cfg.clone(), vec![0.0; cfg.storage_len()]).unwrap();
    let (older, newer) = pair.split_at(pair.len() / 2);
    assert_eq!(&align[..9], &aligner.features(older, newer).unwrap()[..]);
    assert!(
        align.iter().all(|v| v.is_finite()) && align[7] > 0.1,
        "{:?}",
        &align[..9]
    );
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("tensors/projection.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["plane_h"], projection.plane_h);
    assert_eq!(json["normalization"], "metric");
    // A second run into the same folder refuses before touching anything.
    let before = std::fs::read(dir.join("poses_tum.txt")).unwrap();
    let again = run_sequence(
        &terrain,
        default_sensor(scenario),
        &trajectory,
        4,
        &dir,
        &outputs,
        |_, _| {},
    );
    assert!(matches!(
        again,
        Err(lidarpose_std::sim::sequence::SequenceError::Exists(_))
    ));
    assert_eq!(std::fs::read(dir.join("poses_tum.txt")).unwrap(), before);
    let _ = std::fs::remove_dir_all(&dir);
}
