"""A Python replay of a lunar test-split descent against the Rust replay of the same files.

    python python/bench/replay_identity.py [--terrain 2 --trajectory 200] [--out DIR]

Simulates the descent (default: the first of the lunar test split, terrain 2, trajectory
200, as `lidarpose-verify report` flies it) into DIR, replays its KITTI folder with the loop
in Python (Engine.step) and in Rust (replay_in_rust), and prints whether the poses are
bit-identical and both T_errors (the verification metrics, from TUM files).
"""

import argparse
import pathlib

import numpy as np

import lidarpose

def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--terrain", type=int, default=2)
    p.add_argument("--trajectory", type=int, default=200)
    p.add_argument("--out", type=pathlib.Path, default=pathlib.Path("out/py_test_descent"))
    a = p.parse_args()
    if not (a.out / "velodyne").is_dir():
        lidarpose.simulate(scenario="lunar-descent", terrain_seed=a.terrain, seed=a.trajectory, out=str(a.out), mcap=False)
    eng = lidarpose.Engine(sensor="flash")
    stamps, poses = [], []
    for scan, t in lidarpose.read_kitti(a.out):
        poses.append(eng.step(scan, t).pose)
        stamps.append(t)
    py = np.stack(poses)
    rust = lidarpose.replay_in_rust(str(a.out), sensor="flash")
    print(f"{len(py)} poses; bit-identical: {np.array_equal(py, rust)}")
    for name, arr in (("python", py), ("rust", rust)):
        path = a.out / f"{name}_tum.txt"
        lidarpose.write_tum(str(path), stamps, arr)
        m = lidarpose.metrics(str(path), str(a.out / "poses_tum.txt"))
        print(f"{name}: T_error {m['t_error_pct']!r} %, e^T {m['e_t_m']!r} m")


if __name__ == "__main__":
    main()
