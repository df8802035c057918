//! `McapReader` on arbitrary bytes (through a file of this process: the reader takes a
//! path): opening and iterating must return, never panic, and never allocate beyond
//! libFuzzer's malloc limit. The iterator must keep the module's error rules (decode errors
//! are `InvalidData` and reading goes on; at most one container error, last, and then the
//! iterator stays ended), and `summary()` must count exactly what the iterator delivered:
//! clouds and poses per topic, failed messages, and `complete` only without a container
//! error.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidarpose_std::io::mcap_in::{ItemKind, McapItem, McapReader};
use lidarpose_std::io::IoError;
use std::collections::BTreeMap;
use std::path::PathBuf;

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("lidarpose-fuzz-{}-{name}", std::process::id()))
}

fuzz_target!(|data: &[u8]| {
    let path = scratch("in.mcap");
    std::fs::write(&path, data).expect("scratch file");
    let Ok(mut reader) = McapReader::open(&path) else {
        return;
    };
    // [clouds, poses] delivered per topic.
    let mut delivered: BTreeMap<String, [u64; 2]> = BTreeMap::new();
    let mut failed = 0u64;
    let mut container: Option<IoError> = None;
    for item in reader.by_ref() {
        assert!(
            container.is_none(),
            "an item after the container error {container:?}"
        );
        match item {
            Ok(item) => {
                let k = match item.kind() {
                    ItemKind::Cloud => 0,
                    ItemKind::Pose => 1,
                };
                if let McapItem::Cloud { cloud, .. } = &item {
                    assert!(cloud.is_consistent(), "inconsistent cloud {cloud:?}");
                }
                delivered.entry(item.topic().to_string()).or_default()[k] += 1;
            }
            Err(IoError::InvalidData(_)) => failed += 1,
            Err(e) => container = Some(e),
        }
    }
    assert!(reader.next().is_none(), "the iterator must stay ended");
    let summary = reader.summary();
    assert_eq!(summary.complete, container.is_none(), "{container:?}");
    assert_eq!(summary.failed(), failed);
    for (topic, t) in &summary.topics {
        let want = delivered.get(topic).copied().unwrap_or_default();
        assert_eq!([t.clouds, t.poses], want, "topic {topic:?}: {t:?}");
        assert_eq!(t.items, t.clouds + t.poses, "topic {topic:?}: {t:?}");
        assert!(t.messages >= t.skipped + t.failed, "topic {topic:?}: {t:?}");
    }
    for topic in delivered.keys() {
        assert!(
            summary.topics.contains_key(topic),
            "{topic:?} not in the summary"
        );
    }
    let total = |k: usize| delivered.values().map(|c| c[k]).sum::<u64>();
    assert_eq!(summary.items(ItemKind::Cloud), total(0));
    assert_eq!(summary.items(ItemKind::Pose), total(1));
});
