//! Hostile MCAP files (issue 17, finding 9): the reproducers of `shared/data/hostile/` and
//! crafted ones (a zstd bomb, a chunk whose size fields lie). Each gives a clear error, or
//! the right counts, within memory bounded by a small multiple of the file's size.
//!
//! Memory is measured with a counting global allocator (peak bytes held above the level at
//! the start, Rust allocations only: the zstd and lz4 C libraries allocate their decoding
//! contexts with `malloc`). The measured tests take one lock, so that no other test of this
//! binary allocates meanwhile.

use lidarpose_std::io::mcap_in::{ItemKind, McapItem, McapReader, McapReaderOptions, McapSummary};
use lidarpose_std::io::IoError;
use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions};
use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
use std::sync::Mutex;

const HOSTILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data/hostile");

/// `System`, counting the bytes held and their peak.
struct Counting;

static HELD: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let held = HELD.fetch_add(layout.size(), Relaxed) + layout.size();
            PEAK.fetch_max(held, Relaxed);
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(layout) };
        if !p.is_null() {
            let held = HELD.fetch_add(layout.size(), Relaxed) + layout.size();
            PEAK.fetch_max(held, Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        unsafe { System.dealloc(p, layout) };
        HELD.fetch_sub(layout.size(), Relaxed);
    }

    unsafe fn realloc(&self, p: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, layout, new_size) };
        if !q.is_null() {
            if new_size >= layout.size() {
                let held =
                    HELD.fetch_add(new_size - layout.size(), Relaxed) + new_size - layout.size();
                PEAK.fetch_max(held, Relaxed);
            } else {
                HELD.fetch_sub(layout.size() - new_size, Relaxed);
            }
        }
        q
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// One measured test at a time (the counters are global).
static SERIAL: Mutex<()> = Mutex::new(());

/// Everything a read gave: the items, the errors (the first from `open`, if it failed), the
/// summary, and the peak bytes allocated above the start while reading.
struct Read {
    items: Vec<McapItem>,
    errors: Vec<IoError>,
    summary: Option<McapSummary>,
    peak: usize,
}

/// Opens and reads `path` to its end, measuring the peak allocation.
fn read_measured(path: &Path, options: McapReaderOptions) -> Read {
    let base = HELD.load(Relaxed);
    PEAK.store(base, Relaxed);
    let (items, errors, summary) = match McapReader::open_with(path, options) {
        Err(e) => (Vec::new(), vec![e], None),
        Ok(mut reader) => {
            let (mut items, mut errors) = (Vec::new(), Vec::new());
            for item in reader.by_ref() {
                match item {
                    Ok(item) => items.push(item),
                    Err(e) => errors.push(e),
                }
            }
            assert!(reader.is_finished());
            (items, errors, Some(reader.summary().clone()))
        }
    };
    let peak = PEAK.load(Relaxed).saturating_sub(base);
    Read {
        items,
        errors,
        summary,
        peak,
    }
}

/// The bound of every hostile read: 64 KiB plus 16 times the file.
fn assert_bounded(name: &str, path: &Path, peak: usize) {
    let len = std::fs::metadata(path).unwrap().len() as usize;
    let bound = 64 * 1024 + 16 * len;
    eprintln!("{name}: {len}-byte file, peak allocation {peak} bytes (bound {bound})");
    assert!(peak < bound, "{name}: peak {peak} bytes over {bound}");
}

/// The reproducer `name`. The reproducers are the regression cases of issue 17 (finding 9),
/// so a missing one fails the test rather than skipping it.
fn hostile(name: &str) -> PathBuf {
    let path = Path::new(HOSTILE).join(name);
    assert!(
        path.is_file(),
        "{} is missing: the hostile reproducers are required (see shared/data/README.md)",
        path.display()
    );
    path
}

/// The one error of `read`, which must be `Corrupt` at `offset` with every part of `want` in
/// its message; no item delivered.
fn assert_one_corrupt(read: &Read, offset: u64, want: &[&str]) {
    assert!(read.items.is_empty(), "{:?}", read.items);
    assert_eq!(read.errors.len(), 1, "{:?}", read.errors);
    match &read.errors[0] {
        IoError::Corrupt {
            offset: at, msg, ..
        } => {
            assert_eq!(*at, offset, "{msg}");
            for w in want {
                assert!(msg.contains(w), "{w:?} not in {msg:?}");
            }
        }
        e => panic!("expected Corrupt, got {e:?}"),
    }
}

#[test]
fn header_string_claiming_4_gib_is_a_clear_error_at_open() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let path = hostile("mcap_oom_header_string.mcap");
    let read = read_measured(&path, McapReaderOptions::new());
    assert!(read.summary.is_none(), "open must fail");
    assert_one_corrupt(&read, 8, &["bad header record", "profile", "4294967295"]);
    assert_bounded("mcap_oom_header_string", &path, read.peak);
}

#[test]
fn schema_string_claiming_4_gib_is_a_clear_error_at_top_level_and_in_a_chunk() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    for (name, what) in [
        ("mcap_oom_schema_string", "bad schema record: name"),
        (
            "mcap_oom_schema_string_in_chunk",
            "bad schema record in this chunk: name",
        ),
    ] {
        let path = hostile(&format!("{name}.mcap"));
        let read = read_measured(&path, McapReaderOptions::new());
        // The schema record (top level) and the chunk both start at byte 36.
        assert_one_corrupt(&read, 36, &[what, "4294967295"]);
        assert!(!read.summary.unwrap().complete);
        assert_bounded(name, &path, read.peak);
    }
}

#[test]
fn chunk_claiming_1_gib_is_refused_before_anything_is_decompressed() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let path = hostile("mcap_chunk_claims_1gib.mcap");
    let read = read_measured(&path, McapReaderOptions::new());
    assert!(read.items.is_empty());
    assert_eq!(read.errors.len(), 1, "{:?}", read.errors);
    match &read.errors[0] {
        IoError::Unsupported { msg, .. } => {
            // The offset, the claim, the compressed size and the limit (96 × 1024).
            for w in ["chunk at byte 36", "1073741824", "96", "98304", "1024:1"] {
                assert!(msg.contains(w), "{w:?} not in {msg:?}");
            }
        }
        e => panic!("expected Unsupported, got {e:?}"),
    }
    assert_bounded("mcap_chunk_claims_1gib", &path, read.peak);

    // With no ratio bound, the 1 GiB claim passes (it is within max_record_bytes): the
    // decompressor then finds almost nothing, and the buffer never grew to the claim.
    let read = read_measured(
        &path,
        McapReaderOptions::new().max_compression_ratio(u32::MAX),
    );
    assert!(read.items.is_empty());
    assert_eq!(read.errors.len(), 1, "{:?}", read.errors);
    assert!(
        matches!(&read.errors[0], IoError::Corrupt { offset: 36, .. }),
        "{:?}",
        read.errors
    );
    assert_bounded("mcap_chunk_claims_1gib, no ratio bound", &path, read.peak);
}

#[test]
fn two_channels_on_one_topic_are_counted_by_what_they_deliver() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let path = hostile("mcap_summary_kind_mismatch.mcap");
    let read = read_measured(&path, McapReaderOptions::new());
    assert!(read.errors.is_empty(), "{:?}", read.errors);
    let summary = read.summary.unwrap();
    assert!(summary.complete);
    let kinds: Vec<_> = read.items.iter().map(|i| (i.topic(), i.kind())).collect();
    assert_eq!(kinds, [("/x", ItemKind::Pose)]);
    let x = &summary.topics["/x"];
    assert_eq!(
        (x.messages, x.items, x.clouds, x.poses),
        (1, 1, 0, 1),
        "{x:?}"
    );
    assert_eq!(summary.items(ItemKind::Pose), 1);
    assert_eq!(summary.items(ItemKind::Cloud), 0);
    assert_eq!(summary.topics.len(), 1);
    assert_bounded("mcap_summary_kind_mismatch", &path, read.peak);
}

/// A ROS 2 file of one channel whose messages are `payloads`, through the mcap writer.
fn write_mcap(path: &Path, options: WriteOptions, payloads: &[Vec<u8>]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = options.profile("ros2").create(file).unwrap();
    let s = w.add_schema("std_msgs/msg/Empty", "ros2msg", b"").unwrap();
    let ch = w.add_channel(s, "/blob", "cdr", &BTreeMap::new()).unwrap();
    for (k, data) in payloads.iter().enumerate() {
        let header = MessageHeader {
            channel_id: ch,
            sequence: k as u32,
            log_time: k as u64,
            publish_time: k as u64,
        };
        w.write_to_known_channel(&header, data).unwrap();
    }
    w.finish().unwrap();
}

/// Offset of the first chunk record of an MCAP file.
fn first_chunk(bytes: &[u8]) -> usize {
    let mut at = 8;
    while bytes[at] != 0x06 {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap());
        at += 9 + len as usize;
    }
    at
}

#[test]
fn a_zstd_bomb_is_refused_by_the_compression_ratio() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hostile_mcap_bomb");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bomb.mcap");
    // 64 MiB of zeros in one message, one zstd chunk: a few kB on disk.
    write_mcap(
        &path,
        WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .chunk_size(Some(128 << 20)),
        &[vec![0u8; 64 << 20]],
    );
    let bytes = std::fs::read(&path).unwrap();
    assert!(bytes.len() < 64 * 1024, "{} bytes", bytes.len());
    let chunk = first_chunk(&bytes);
    let read = read_measured(&path, McapReaderOptions::new());
    assert!(read.items.is_empty());
    assert_eq!(read.errors.len(), 1, "{:?}", read.errors);
    match &read.errors[0] {
        IoError::Unsupported { msg, .. } => {
            assert!(msg.contains(&format!("chunk at byte {chunk}")), "{msg}");
            assert!(msg.contains("max_compression_ratio"), "{msg}");
        }
        e => panic!("expected Unsupported, got {e:?}"),
    }
    assert_bounded("zstd bomb (64 MiB of zeros)", &path, read.peak);
}

#[test]
fn a_chunk_whose_sizes_lie_delivers_none_of_its_messages_crc_or_not() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("hostile_mcap_lying");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("lying.mcap");
    let payloads: Vec<Vec<u8>> = (0..3u8).map(|k| vec![k; 300]).collect();
    for (compression, crc) in [
        (Some(Compression::Lz4), false),
        (Some(Compression::Lz4), true),
        (None, false),
        (None, true),
    ] {
        write_mcap(
            &path,
            WriteOptions::new()
                .compression(compression)
                .calculate_chunk_crcs(crc),
            &payloads,
        );
        let whole = std::fs::read(&path).unwrap();
        let chunk = first_chunk(&whole);
        // A compressed chunk's claimed uncompressed size; an uncompressed chunk's records'
        // size (the compression name is empty, so it follows the name's length at once).
        let size_at = chunk + 9 + if compression.is_some() { 16 } else { 32 };
        let size = u64::from_le_bytes(whole[size_at..size_at + 8].try_into().unwrap());
        // Too small (the second message overruns it) and, for the claim, too large (the
        // data ends first). A record running past an uncompressed chunk's size overflowed
        // the `mcap` crate's count.
        let lies: &[u64] = if compression.is_some() {
            &[size - 400, size + 100]
        } else {
            &[size - 400, size - 5]
        };
        for &claim in lies {
            let mut bytes = whole.clone();
            bytes[size_at..size_at + 8].copy_from_slice(&claim.to_le_bytes());
            std::fs::write(&path, &bytes).unwrap();
            let read = read_measured(&path, McapReaderOptions::new());
            let want = if crc && compression.is_none() {
                "CRC"
            } else {
                "bad"
            };
            assert_one_corrupt(&read, chunk as u64, &["chunk", want]);
            let summary = read.summary.unwrap();
            assert_eq!((summary.messages(), summary.chunks), (0, 0), "{summary:?}");
            assert_bounded("lying chunk", &path, read.peak);
        }
    }
}
