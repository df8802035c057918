"""The per-call cost of Engine.step from Python against the engine's own time in Rust.

    python python/bench/step_overhead.py [SEQ_DIR] [--frames N]

Steps the scans of a KITTI folder (simulated into SEQ_DIR when it has none), already in
memory, through one engine; for each call, the wall time seen from Python minus the time the
engine measured inside Rust (Estimate.times["engine_ns"]) is the binding's overhead: the call,
the input checks, the GIL released and taken back, and the Estimate's arrays and dicts.
"""

import argparse
import pathlib
import statistics
import time

import lidarpose


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("seq_dir", nargs="?", default="out/py_bench_seq", type=pathlib.Path)
    p.add_argument("--frames", type=int, default=150)
    a = p.parse_args()
    if not (a.seq_dir / "velodyne").is_dir():
        lidarpose.simulate(scenario="lunar-descent", terrain_seed=2, seed=2, out=str(a.seq_dir), mcap=False)
    scans = list(lidarpose.read_kitti(a.seq_dir))[: a.frames]
    eng = lidarpose.Engine(sensor="flash")
    wall, inside = [], []
    for scan, t in scans:
        start = time.perf_counter_ns()
        est = eng.step(scan, t)
        wall.append(time.perf_counter_ns() - start)
        inside.append(est.times["engine_ns"])
    # The reset frame has no pair; leave it out.
    over = [w - e for w, e in zip(wall[1:], inside[1:])]
    print(f"{len(over)} steps of {len(scans[0][0])}-point scans")
    print(f"step from Python: median {statistics.median(wall[1:]) / 1e3:.1f} us")
    print(f"inside the engine (Rust): median {statistics.median(inside[1:]) / 1e3:.1f} us")
    print(f"binding overhead: median {statistics.median(over) / 1e3:.1f} us, p90 {sorted(over)[int(0.9 * len(over))] / 1e3:.1f} us")


if __name__ == "__main__":
    main()
