//! Issue #17, finding 3: memory is accounted per handle. Each engine's frame arena is its
//! own (capacity, high-water, overflows), init proves it by warm-up inferences so a budget
//! too small fails there with the size needed, `arena_bytes_needed` gives that size, and
//! dropping the engine gives the arena back. Runs with the frame arena installed (this
//! crate's global allocator). The tests share the process's arena table, so they run one at
//! a time (`ONE_AT_A_TIME`).

extern crate lidarpose;

use lidarpose_core::engine::arena::{self, HandleArena, MAX_ARENAS};
use lidarpose_core::profile::Sensor;
use lidarpose_core::{Engine, Error};
use std::sync::Mutex;

mod common;
use common::model_bytes;

static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// The number in "… need N bytes …" of an init refusal.
fn bytes_named(detail: &str) -> usize {
    let after = detail
        .split("need ")
        .nth(1)
        .expect("the size needed is named");
    after
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .expect("a byte count")
}

#[test]
fn a_too_small_arena_fails_at_init_with_the_size_it_needs() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let bytes = model_bytes("flight.onnx");
    let cfg = Sensor::FlashLunar.engine_config();
    let needed = Engine::arena_bytes_needed(&bytes, cfg).expect("measured");
    // Before: a 256 KiB arena passed init and the reset frame, then failed every frame.
    let e = Engine::new(&bytes, cfg.with_arena(256 << 10))
        .err()
        .expect("a 256 KiB arena is refused at init");
    assert_eq!(e.code, Error::ArenaExhausted, "{e}");
    assert!(e.detail.contains("arena_bytes 262144"), "{e}");
    assert_eq!(bytes_named(&e.detail), needed, "{e}");
    // What it names is enough for the frames, not only for init: 40 real scans, none
    // exhausting the arena, and the mark stays inside it.
    let mut engine = Engine::new(&bytes, cfg.with_arena(needed)).expect("the named size works");
    for (t, pts) in common::lunar_scans(40) {
        let est = engine.step(pts, *t).expect("no frame exhausts the arena");
        assert!(est.health.arena_high_water as usize <= needed);
    }
    let s = engine.arena_stats().expect("installed");
    assert_eq!((s.capacity, s.overflows), (needed, 0));
    println!(
        "flight.onnx, lunar config: arena_bytes_needed {needed} B, high-water over 40 frames {} B",
        s.high_water
    );
    // And it is not loose: a quarter of it fails at init.
    let e = Engine::new(&bytes, cfg.with_arena(needed / 4))
        .err()
        .expect("a quarter of the need is refused");
    assert_eq!(e.code, Error::ArenaExhausted);
}

#[test]
fn each_handle_has_its_own_arena_and_gives_it_back() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let bytes = model_bytes("flight.onnx");
    let cfg = Sensor::FlashLunar.engine_config();
    let before = arena::stats();
    let (small, large) = (8 << 20, 24 << 20);
    let mut a = Engine::new(&bytes, cfg.with_arena(small)).expect("a");
    let b = Engine::new(&bytes, cfg.with_arena(large)).expect("b");
    let (sa, sb) = (a.arena_stats().expect("a's"), b.arena_stats().expect("b's"));
    assert_eq!((sa.capacity, sb.capacity), (small, large));
    let both = arena::stats();
    assert_eq!(both.arenas, before.arenas + 2);
    assert_eq!(both.capacity, before.capacity + small + large);
    // a's frames move a's mark and counters only.
    for (t, pts) in common::lunar_scans(10).iter() {
        a.step(pts, *t).expect("a steps");
    }
    assert_eq!(
        b.arena_stats(),
        Some(sb),
        "b's arena is untouched by a's frames"
    );
    assert!(a.arena_stats().expect("a's").high_water >= sa.high_water);
    drop(a);
    drop(b);
    let after = arena::stats();
    assert_eq!(
        (after.arenas, after.capacity),
        (before.arenas, before.capacity),
        "dropping the engines gave their arenas back"
    );
    // Over and over: nothing accumulates (before, the arena only ever grew).
    for _ in 0..3 {
        drop(Engine::new(&bytes, cfg.with_arena(large)).expect("again"));
    }
    assert_eq!(arena::stats().capacity, before.capacity);
}

#[test]
fn handles_on_two_threads_keep_their_own_marks() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let run = |name: &'static str, sensor: Sensor, arena_bytes: usize| {
        std::thread::spawn(move || {
            let bytes = model_bytes(name);
            let mut e =
                Engine::new(&bytes, sensor.engine_config().with_arena(arena_bytes)).expect("init");
            for (t, pts) in common::lunar_scans(8).iter() {
                if sensor == Sensor::FlashLunar {
                    e.step(pts, *t).expect("steps");
                }
            }
            e.arena_stats().expect("installed")
        })
    };
    let lunar = run("flight.onnx", Sensor::FlashLunar, 16 << 20);
    let drone = run("flight_drone.onnx", Sensor::Vlp16Drone, 12 << 20);
    let (l, d) = (lunar.join().expect("lunar"), drone.join().expect("drone"));
    assert_eq!((l.capacity, d.capacity), (16 << 20, 12 << 20));
    assert_eq!((l.overflows, d.overflows), (0, 0));
    assert!(l.high_water > 0 && d.high_water > 0);
    assert_ne!(l.high_water, d.high_water, "two models, two marks");
}

#[test]
fn at_most_max_arenas_handles_hold_one_and_a_freed_slot_is_reused() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let live = arena::stats().arenas;
    let mut held = Vec::new();
    let refusal = loop {
        match HandleArena::new(4096) {
            Ok(Some(a)) => held.push(a),
            Ok(None) => panic!("the frame arena is this test's global allocator"),
            Err(e) => break e,
        }
        assert!(held.len() <= MAX_ARENAS, "more arenas than the table holds");
    };
    assert_eq!(refusal, Error::TooManyHandles);
    assert_eq!(held.len() + live, MAX_ARENAS);
    // An engine is refused the same way, with the field named, before it is built.
    let bytes = model_bytes("flight.onnx");
    let e = Engine::new(&bytes, Sensor::FlashLunar.engine_config())
        .err()
        .expect("no slot left");
    assert_eq!(e.code, Error::TooManyHandles, "{e}");
    assert!(e.detail.contains("arena_bytes"), "{e}");
    held.pop();
    assert!(HandleArena::new(4096).expect("a slot again").is_some());
}

#[test]
fn an_arena_whose_blocks_outlive_it_is_retired_until_they_go() {
    // A block allocated in a handle's frame scope and still alive when the handle goes (as a
    // runtime's thread-local cache can hold one on the thread that ran the frames) keeps the
    // arena retired, not freed; the last block's free, on another thread, gives it back.
    // (Until issue #18 tract's matrix-product cache on a worker thread made such a block; the
    // contract-2 graph's warm-up sizes that cache on the heap, so the test makes its own.)
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let before = arena::stats();
    let handle = HandleArena::new(1 << 20)
        .expect("a slot")
        .expect("the frame arena is this test's global allocator");
    let block: Vec<u8> = {
        let _scope = handle.enter();
        vec![7u8; 64 << 10]
    };
    assert!(
        handle.stats().in_use >= 64 << 10,
        "the block is the arena's"
    );
    drop(handle);
    let retired = arena::stats();
    assert_eq!(
        retired.arenas,
        before.arenas + 1,
        "kept while a block lives"
    );
    assert!(retired.in_use > before.in_use);
    let worker = std::thread::spawn(move || {
        assert_eq!(
            block.iter().map(|&b| u64::from(b)).sum::<u64>(),
            7 * (64 << 10)
        );
        drop(block);
    });
    worker.join().expect("worker");
    let after = arena::stats();
    assert_eq!(
        (after.arenas, after.capacity, after.in_use),
        (before.arenas, before.capacity, before.in_use),
        "the last block's free gave the region back"
    );
}
